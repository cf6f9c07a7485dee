"""The object as a MuJoCo body: its collision pieces, its own mass properties, in metres.

``object_model`` combines the collision shape (``collision``) with the mass
properties of the original mesh (``mass``), converted from the mesh's units
(``--units m|cm|mm``) to metres: the body frame is the mesh's frame scaled,
so a contact p of the run is at ``scale * p`` in it. ``add_object_body``
adds it to an ``mujoco.MjSpec``: a free body whose mass, centre of mass and
full inertia are set explicitly (MuJoCo would otherwise take them from the
hulls), with one mesh geom per piece. ``load_run_mesh`` is the one place a
command loads the mesh a run recorded.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..constants import LENGTH_UNITS_M, MAX_OBJECT_SIZE_M, MIN_OBJECT_SIZE_M
from ..errors import InvalidInputError, MeshError, printable

__all__ = [
    "GeomContact",
    "ObjectModel",
    "RunMesh",
    "add_object_body",
    "length_scale",
    "load_run_mesh",
    "object_model",
]


def length_scale(units: str) -> float:
    """Metres per mesh unit for ``--units`` (``m``, ``cm``, ``mm``).

    Raises
    ------
    InvalidInputError
        Another name.
    """
    if units not in LENGTH_UNITS_M:
        raise InvalidInputError(f"--units must be one of {', '.join(LENGTH_UNITS_M)}, got {units!r}")
    return LENGTH_UNITS_M[units]


@dataclass(frozen=True)
class GeomContact:
    """A geom's contact parameters, as MuJoCo's geom attributes of the same names.

    condim : int
        1 (frictionless), 3 (sliding friction), 4 (and torsional), 6 (and rolling).
    friction : (3,) float
        Sliding, torsional, rolling.
    solref : (2,) float
        Time constant (s) and damping ratio.
    solimp : (5,) float
        dmin, dmax, width (m), midpoint, power.
    """

    condim: int
    friction: tuple
    solref: tuple
    solimp: tuple

    def apply(self, geom) -> None:
        """Set these parameters on an ``MjsGeom``."""
        geom.condim = int(self.condim)
        geom.friction = [float(x) for x in self.friction]
        geom.solref = [float(x) for x in self.solref]
        geom.solimp = [float(x) for x in self.solimp]

    def describe(self) -> dict:
        return {"condim": self.condim, "friction": list(self.friction), "solref": list(self.solref), "solimp": list(self.solimp)}


@dataclass(frozen=True)
class ObjectModel:
    """The object in metres: collision pieces and the original mesh's mass properties.

    Attributes
    ----------
    pieces : tuple of (v_i, 3) float64
        Collision pieces' vertices, metres, body frame.
    faces : tuple of (f_i, 3) int64
        Their hull triangles.
    mass : float
        kg.
    centre : (3,) float
        Centre of mass, metres, body frame.
    inertia : (3, 3) float
        Inertia tensor about the centre, kg m^2, body frame.
    axes : (3, 3) float
        Principal axes of inertia as columns (smallest moment first), right-handed.
    size : float
        The largest distance between two of the mesh's vertices, metres.
    scale : float
        Metres per mesh unit.
    units : str
    mass_method : str
        ``"surface"`` or ``"grid"`` (``mass.mass_properties``).
    """

    pieces: tuple
    faces: tuple
    mass: float
    centre: np.ndarray
    inertia: np.ndarray
    axes: np.ndarray
    size: float
    scale: float
    units: str
    mass_method: str

    @property
    def half_size(self) -> float:
        """Half the object's size, metres (the lever arm of ``simulate``'s torque disturbances)."""
        return 0.5 * self.size

    def describe(self) -> dict:
        """The model as a run's metadata records it."""
        return {
            "units": self.units, "scale_m": self.scale, "mass_kg": self.mass, "centre_m": [float(x) for x in self.centre],
            "inertia_kg_m2": [[float(x) for x in row] for row in self.inertia],
            "principal_axes": [[float(x) for x in row] for row in self.axes], "size_m": self.size,
            "mass_from": self.mass_method, "pieces": len(self.pieces),
        }


def principal_axes(inertia: np.ndarray) -> np.ndarray:
    """(3, 3) unit columns: the principal axes of ``inertia``, smallest moment first, each with its largest
    component positive, the third the cross product of the first two (deterministic for a given tensor)."""
    _, vectors = np.linalg.eigh(np.asarray(inertia, dtype=np.float64))
    for k in range(2):
        column = vectors[:, k]
        if column[np.argmax(np.abs(column))] < 0:
            vectors[:, k] = -column
    vectors[:, 2] = np.cross(vectors[:, 0], vectors[:, 1])
    return vectors


def object_model(mesh, shape, *, units: str = "m", mass: float = 0.1) -> ObjectModel:
    """The object in metres (module docstring).

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The original mesh, closed, in its file's units.
    shape : CollisionShape
        Its collision shape (``collision.collision_shape``), same units.
    units : {"m", "cm", "mm"}
        The mesh's units.
    mass : float
        kg, > 0.

    Raises
    ------
    InvalidInputError
        Bad units or mass, or an object under ``MIN_OBJECT_SIZE_M`` or over
        ``MAX_OBJECT_SIZE_M`` across at those units (one line naming --units).
    MeshError
        The mesh bounds no volume.
    """
    from ..surface.edges import object_size
    from .mass import mass_properties

    scale = length_scale(units)
    if not (isinstance(mass, (int, float)) and math.isfinite(mass) and mass > 0):
        raise InvalidInputError(f"--mass must be a finite number of kg > 0, got {mass}")
    size = object_size(np.asarray(mesh.vertices, dtype=np.float64)) * scale
    if not (MIN_OBJECT_SIZE_M <= size <= MAX_OBJECT_SIZE_M):
        raise InvalidInputError(
            f"the object is {size:.4g} m across at --units {units}: give the mesh's units with --units m, cm or mm "
            f"(objects from {1000 * MIN_OBJECT_SIZE_M:g} mm to {MAX_OBJECT_SIZE_M:g} m across)"
        )
    solid = mass_properties(mesh)
    density = mass / solid.volume  # per cubic mesh unit
    inertia = solid.inertia * density * scale**2  # kg m^2: mass fixed, lengths scaled
    return ObjectModel(
        pieces=shape.scaled(scale), faces=tuple(shape.faces), mass=float(mass), centre=solid.centre * scale,
        inertia=inertia, axes=principal_axes(inertia), size=float(size), scale=scale, units=units, mass_method=solid.method,
    )


def add_object_body(spec, model: ObjectModel, contact: GeomContact, *, name: str = "object", free: bool = True):
    """Add the object to an ``mujoco.MjSpec`` and return its body (an ``MjsBody``).

    The body sits at the world's origin with the mesh's frame (a free joint
    when ``free``); its mass, centre of mass and full inertia are explicit;
    each collision piece is a mesh ``{name}_piece{i}`` and a geom of it, with
    ``contact``'s parameters, no mass of its own, in contact group bit 0
    (``contype`` 1, ``conaffinity`` 1).
    """
    from .mujoco_import import mujoco_module

    mujoco = mujoco_module()
    body = spec.worldbody.add_body(name=name)
    if free:
        body.add_freejoint(name=f"{name}_free")
    body.explicitinertial = True
    body.mass = model.mass
    body.ipos = [float(x) for x in model.centre]
    i = model.inertia
    body.fullinertia = [float(i[0, 0]), float(i[1, 1]), float(i[2, 2]), float(i[0, 1]), float(i[0, 2]), float(i[1, 2])]
    for k, (vertices, faces) in enumerate(zip(model.pieces, model.faces)):
        mesh = spec.add_mesh(name=f"{name}_piece{k}")
        mesh.uservert = np.asarray(vertices, dtype=np.float64).reshape(-1).tolist()
        mesh.userface = np.asarray(faces, dtype=np.int64).reshape(-1).tolist()
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL  # never used (the body's inertia is explicit); never fails on a sliver
        geom = body.add_geom(name=f"{name}_geom{k}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh.name)
        geom.density = 0.0
        geom.contype, geom.conaffinity = 1, 1
        contact.apply(geom)
    return body


@dataclass(frozen=True)
class RunMesh:
    """A run's mesh: its path, the loaded mesh (scaled by the run's ``--scale``), the file's sha256, that scale."""

    path: Path
    mesh: object
    sha256: str
    scale: float = 1.0


def load_run_mesh(metadata: dict, mesh: str | os.PathLike | None = None, allow_changed_mesh: bool = False) -> RunMesh:
    """The mesh of a run: ``mesh`` when given, else the one its metadata records, scaled by the run's ``--scale``
    (its contacts are in the scaled units).

    The one place the commands that simulate a run load its object: the file
    is checked to be the run's by its sha256 (``surface.recorded.check_mesh_matches``)
    unless ``allow_changed_mesh``; ``RunMesh.sha256`` is the digest of the file used.

    Raises
    ------
    MeshError
        The run's object is a point cloud, or it records no mesh (contacts
        from a file) and none is given, or the recorded mesh is not there,
        or the file is not a mesh.
    MeshChangedError
        The file's sha256 is not the run's (one line naming ``--allow-changed-mesh``).
    """
    from ..surface.mesh import load_mesh
    from ..surface.recorded import check_mesh_matches
    from ..surface.objects import object_kind, scaled
    from ..validation import check_scale

    if mesh is not None:
        path = Path(mesh)
    else:
        if metadata.get("object") == "cloud":
            raise MeshError("the run's object is a point cloud: simulation needs a closed mesh, give --mesh PATH")
        recorded = metadata.get("mesh")
        if not recorded:
            raise MeshError("the run records no mesh (its contacts came from a file): give --mesh PATH")
        path = Path(recorded)
        if not path.exists():
            raise MeshError(f"the run's mesh {printable(str(recorded))} is not there: give --mesh PATH")
    if object_kind(path) == "cloud":
        raise MeshError(f"{printable(str(path))} is a point cloud: simulation needs a closed mesh")
    digest = check_mesh_matches(metadata, path, allow_changed_mesh)
    factor = check_scale(metadata.get("scale"))
    return RunMesh(path, scaled(load_mesh(path), factor), digest, factor)
