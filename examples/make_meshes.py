"""Regenerate graspscan's bundled test meshes (binary STL) in ``meshes/``.

Six watertight, consistently wound, outward-oriented objects in the spirit of
the paper's Figure 13 (§7.2):

- ``box.stl``: a 2 x 1.4 x 1 box; not a cube, so the facet sampler (same count
  per facet) and the area sampler (count per facet by area) differ visibly.
- ``triangular_prism.stl``: an equilateral triangle (side 1.6) extruded by 2.
- ``l_prism.stl``: a non-convex L-shaped prism.
- ``star_prism.stl``: a five-pointed star extruded.
- ``stepped_cross.stl``: a ziggurat of three cross-shaped tiers, each smaller
  than the one below: a complex non-convex polyhedron of 40 planar facets,
  two of them ring-shaped (a facet with a hole in it).
- ``torus.stl``: a torus (radii 1 and 0.4) of 4096 triangles, the curved
  object, for ``normals="smooth"``.

The surfaces are built directly (no boolean operations) and written by a few
lines of numpy, so the files are byte-identical every run::

    python examples/make_meshes.py            # writes meshes/ of this checkout
    python examples/make_meshes.py OUT_DIR    # writes elsewhere
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HEADER = b"graspscan test mesh, written by examples/make_meshes.py".ljust(80, b" ")

STL_RECORD = np.dtype(
    [("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")]
)


def write_binary_stl(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Write triangles as binary STL: fixed header, count, then one record each."""
    triangles = vertices[faces]
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    records = np.zeros(len(faces), dtype=STL_RECORD)
    records["normal"] = normals
    records["vertices"] = triangles
    with open(path, "wb") as handle:
        handle.write(HEADER)
        handle.write(np.uint32(len(faces)).tobytes())
        handle.write(records.tobytes())


# --------------------------------------------------------------------------
# prisms: a simple polygon extruded along z


def ear_clip(polygon: np.ndarray) -> list[tuple[int, int, int]]:
    """Triangulate a simple counter-clockwise polygon, (k, 2), by ear clipping.

    A corner whose turn is within ``flat`` of straight is never an ear: a
    pentagram's outline has inner corners in line with outer points, and an
    ear there would be a zero-area sliver.
    """
    flat = 1e-9 * float(np.ptp(polygon, axis=0).max()) ** 2

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    remaining = list(range(len(polygon)))
    triangles = []
    while len(remaining) > 3:
        for j in range(len(remaining)):
            a, b, c = remaining[j - 1], remaining[j], remaining[(j + 1) % len(remaining)]
            pa, pb, pc = polygon[a], polygon[b], polygon[c]
            if cross(pa, pb, pc) <= flat:
                continue  # reflex or flat corner: not an ear
            others = [i for i in remaining if i not in (a, b, c)]
            if any(
                cross(pa, pb, polygon[i]) >= 0.0
                and cross(pb, pc, polygon[i]) >= 0.0
                and cross(pc, pa, polygon[i]) >= 0.0
                for i in others
            ):
                continue  # another vertex inside: cutting this ear would cross the boundary
            triangles.append((a, b, c))
            remaining.pop(j)
            break
        else:
            raise ValueError("polygon is not simple and counter-clockwise")
    triangles.append(tuple(remaining))
    return triangles


def prism(polygon, z_low: float, z_high: float):
    """A counter-clockwise polygon (k, 2) extruded from z_low to z_high.

    Returns vertices (2k, 3): the bottom ring, then the top ring, and faces
    wound counter-clockwise seen from outside.
    """
    polygon = np.asarray(polygon, dtype=np.float64)
    k = len(polygon)
    bottom = np.column_stack((polygon, np.full(k, z_low)))
    top = np.column_stack((polygon, np.full(k, z_high)))
    vertices = np.vstack((bottom, top))
    cap = np.array(ear_clip(polygon), dtype=np.int64)
    faces = [cap + k, cap[:, ::-1]]  # top looks up (+z), bottom looks down
    for i in range(k):
        j = (i + 1) % k
        # the side under edge i -> j faces outward, to the right of the edge
        faces.append(np.array([[i, j, j + k], [i, j + k, i + k]]))
    return vertices, np.vstack(faces)


def box():
    return prism([(-1.0, -0.7), (1.0, -0.7), (1.0, 0.7), (-1.0, 0.7)], -0.5, 0.5)


def triangular_prism():
    side = 1.6
    corners = [(-side / 2, -side * np.sqrt(3) / 6), (side / 2, -side * np.sqrt(3) / 6),
               (0.0, side * np.sqrt(3) / 3)]
    return prism(corners, -1.0, 1.0)


def l_prism():
    outline = [(0.0, 0.0), (2.0, 0.0), (2.0, 0.8), (0.8, 0.8), (0.8, 2.0), (0.0, 2.0)]
    return prism(np.array(outline) - 1.0, -0.5, 0.5)


def star_prism():
    # a regular pentagram's outline: points at radius 1, inner corners at
    # radius 1 * sin(18°) / sin(126°) ~ 0.382, a point straight up
    angle = np.pi / 2 + np.arange(10) * np.pi / 5
    radius = np.where(np.arange(10) % 2 == 0, 1.0, np.sin(np.pi / 10) / np.sin(7 * np.pi / 10))
    return prism(np.column_stack((radius * np.cos(angle), radius * np.sin(angle))), -0.25, 0.25)


# --------------------------------------------------------------------------
# stepped cross: the boundary of a union of grid cells


def cell_boundary(edges_x, edges_y, edges_z, filled: np.ndarray):
    """The surface around the filled cells of a rectilinear grid.

    Every face between a filled cell and an empty one (or the outside) becomes
    two triangles on the grid's vertices, so neighbouring faces share whole
    edges: the surface is watertight wherever no two filled cells touch along
    an edge only.
    """
    nx, ny, nz = filled.shape
    shape = (nx + 1, ny + 1, nz + 1)
    grid = np.stack(np.meshgrid(edges_x, edges_y, edges_z, indexing="ij"), axis=-1)
    vertex_id = np.arange(np.prod(shape)).reshape(shape)
    padded = np.pad(filled, 1)
    quads = []
    for axis in range(3):
        # cells whose neighbour one step up along `axis` differs
        lower = padded[tuple(slice(0, -1) if a == axis else slice(1, -1) for a in range(3))]
        upper = padded[tuple(slice(1, None) if a == axis else slice(1, -1) for a in range(3))]
        for sign, where in ((+1, lower & ~upper), (-1, upper & ~lower)):
            # index of the face: the grid plane between the two cells
            for index in np.argwhere(where):
                plane = list(index)
                # the two axes spanning the face, ordered so (a, b, axis) is right-handed
                a, b = (axis + 1) % 3, (axis + 2) % 3
                corner = []
                for da, db in ((0, 0), (1, 0), (1, 1), (0, 1)):
                    at = plane.copy()
                    at[a] += da
                    at[b] += db
                    corner.append(vertex_id[tuple(at)])
                quads.append(corner if sign > 0 else corner[::-1])
    quads = np.array(quads, dtype=np.int64)
    faces = np.vstack((quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]))
    vertices = grid.reshape(-1, 3)
    # keep only the vertices used, in order
    used = np.unique(faces)
    remap = np.full(len(vertices), -1)
    remap[used] = np.arange(len(used))
    return vertices[used], remap[faces]


def stepped_cross():
    # three cross-shaped tiers (half arm length, half arm width), 0.4 high each
    tiers = [(1.1, 0.5), (0.7, 0.3), (0.3, 0.1)]
    edges = np.unique(np.concatenate([[-h, h] for tier in tiers for h in tier]))
    edges_z = np.array([-0.6, -0.2, 0.2, 0.6])
    centres = 0.5 * (edges[:-1] + edges[1:])
    cx, cy = np.meshgrid(centres, centres, indexing="ij")
    filled = np.zeros((len(centres), len(centres), len(tiers)), dtype=bool)
    for level, (length, width) in enumerate(tiers):
        filled[:, :, level] = ((np.abs(cx) < length) & (np.abs(cy) < width)) | (
            (np.abs(cx) < width) & (np.abs(cy) < length)
        )
    return cell_boundary(edges, edges, edges_z, filled)


# --------------------------------------------------------------------------
# torus


def torus(major: float = 1.0, minor: float = 0.4, around: int = 64, tube: int = 32):
    u = 2.0 * np.pi * np.arange(around) / around
    v = 2.0 * np.pi * np.arange(tube) / tube
    uu, vv = np.meshgrid(u, v, indexing="ij")
    ring = major + minor * np.cos(vv)
    vertices = np.stack((ring * np.cos(uu), ring * np.sin(uu), minor * np.sin(vv)), axis=-1)
    i, j = np.meshgrid(np.arange(around), np.arange(tube), indexing="ij")
    a = i * tube + j
    b = ((i + 1) % around) * tube + j
    c = ((i + 1) % around) * tube + (j + 1) % tube
    d = i * tube + (j + 1) % tube
    # (a, b, c): +u then +v, whose cross product points away from the tube's axis
    faces = np.vstack((np.column_stack((a.ravel(), b.ravel(), c.ravel())),
                       np.column_stack((a.ravel(), c.ravel(), d.ravel()))))
    return vertices.reshape(-1, 3), faces


MESHES = {
    "box.stl": box,
    "triangular_prism.stl": triangular_prism,
    "l_prism.stl": l_prism,
    "star_prism.stl": star_prism,
    "stepped_cross.stl": stepped_cross,
    "torus.stl": torus,
}


def main(argv: list[str]) -> None:
    out = Path(argv[0]) if argv else Path(__file__).resolve().parent.parent / "meshes"
    out.mkdir(parents=True, exist_ok=True)
    for name, build in MESHES.items():
        vertices, faces = build()
        write_binary_stl(out / name, vertices, faces)
        print(f"wrote {out / name}: {len(faces)} triangles")


if __name__ == "__main__":
    main(sys.argv[1:])
