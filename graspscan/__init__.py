"""graspscan: every four-finger force-closure grasp of an object.

The positive-span filter of the paper (``reference/positive-span-filter-paper.md``)
rejects most grasps cheaply; an exact second-order-cone test on the true
quadratic Coulomb cones (Clarabel) decides the rest.
"""

from ._version import __version__
from .exact import decide, force_closure_margin, is_force_closure, verify_certificates
from .contacts import Contacts, read_contacts, write_contacts_parquet
from .enumeration import GraspEnumeration, enumerate_grasps
from .mesh import MeshWarning, load_mesh, mesh_sha256
from .pipeline import Counts
from .sampling import sample_contacts
from .span import filter_reasons, filter_reasons_reference, positive_span_filter

__all__ = [
    "__version__",
    "Contacts",
    "Counts",
    "GraspEnumeration",
    "MeshWarning",
    "decide",
    "enumerate_grasps",
    "filter_reasons",
    "filter_reasons_reference",
    "force_closure_margin",
    "is_force_closure",
    "load_mesh",
    "mesh_sha256",
    "positive_span_filter",
    "read_contacts",
    "sample_contacts",
    "verify_certificates",
    "write_contacts_parquet",
]
