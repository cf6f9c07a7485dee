"""graspscan: every four-finger force-closure grasp of an object.

The positive-span filter of the paper (*Positive Span of Force and Torque
Components in Three Dimensional Four Finger Force Closure Grasps*, ``docs/method.md``)
rejects most grasps cheaply; an exact second-order-cone test on the true
quadratic Coulomb cones (Clarabel) decides the rest.
"""

from typing import TYPE_CHECKING

from ._version import __version__

if TYPE_CHECKING:  # for type checkers and the API docs (griffe); at run time the names load lazily
    from .contacts import Contacts
    from .errors import MeshWarning
    from .exact import decide, force_closure_margin, is_force_closure, verify_certificates
    from .filter import filter_reasons, filter_reasons_reference, positive_span_filter
    from .fingertips import GraspFingertips, grasp_fingertips
    from .hand.run import reach_with_hand
    from .io.contacts_file import read_contacts, write_contacts_parquet
    from .record import Counts, SamplingOptions
    from .run.enumeration import GraspEnumeration, enumerate_grasps
    from .sim.run import simulate_grasps
    from .surface.mesh import load_mesh, mesh_sha256
    from .surface.objects import load_object, sample_object
    from .surface.sampling import sample_contacts

# The public names are imported on first use (PEP 562), so that ``import
# graspscan`` and the command line's start (``graspscan --version``, ``-h``) do
# not pay for numpy, trimesh, scipy and the solver.
_EXPORTS = {
    "decide": "exact",
    "force_closure_margin": "exact",
    "is_force_closure": "exact",
    "verify_certificates": "exact",
    "Contacts": "contacts",
    "GraspFingertips": "fingertips",
    "grasp_fingertips": "fingertips",
    "read_contacts": "io.contacts_file",
    "write_contacts_parquet": "io.contacts_file",
    "MeshWarning": "errors",
    "load_mesh": "surface.mesh",
    "mesh_sha256": "surface.mesh",
    "Counts": "record",
    "SamplingOptions": "record",
    "GraspEnumeration": "run.enumeration",
    "enumerate_grasps": "run.enumeration",
    "sample_contacts": "surface.sampling",
    "load_object": "surface.objects",
    "sample_object": "surface.objects",
    "filter_reasons": "filter",
    "filter_reasons_reference": "filter",
    "positive_span_filter": "filter",
    "reach_with_hand": "hand.run",
    "simulate_grasps": "sim.run",
}


def __getattr__(name: str):
    """A public name or a submodule, imported when first asked for."""
    import importlib

    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    elif importlib.util.find_spec(f"{__name__}.{name}") is not None:
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


__all__ = [
    "__version__",
    "Contacts",
    "Counts",
    "GraspEnumeration",
    "GraspFingertips",
    "MeshWarning",
    "SamplingOptions",
    "decide",
    "enumerate_grasps",
    "filter_reasons",
    "filter_reasons_reference",
    "force_closure_margin",
    "grasp_fingertips",
    "is_force_closure",
    "load_mesh",
    "load_object",
    "mesh_sha256",
    "positive_span_filter",
    "read_contacts",
    "reach_with_hand",
    "sample_contacts",
    "sample_object",
    "simulate_grasps",
    "verify_certificates",
    "write_contacts_parquet",
]
