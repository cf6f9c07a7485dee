"""Write a mesh scaled to given extents (or a longest side), in metres: a hand-sized object.

    python examples/scaled_mesh.py meshes/box.stl box8.stl --extents 0.08 0.06 0.05
    python examples/scaled_mesh.py duck_vhacd.obj duck8.stl --longest 0.08
"""

from __future__ import annotations

import argparse
from pathlib import Path

import trimesh


def scaled_copy(source: Path, target: Path, extents=None, longest: float | None = None) -> Path:
    """``source`` scaled per axis to ``extents`` (3,), or uniformly to a ``longest`` side, written to ``target``."""
    mesh = trimesh.load(source, force="mesh")
    if extents is not None:
        mesh.apply_scale([want / have for want, have in zip(extents, mesh.extents)])
    elif longest is not None:
        mesh.apply_scale(longest / float(mesh.extents.max()))
    mesh.export(target)
    return target


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("source", type=Path)
    parser.add_argument("target", type=Path)
    size = parser.add_mutually_exclusive_group(required=True)
    size.add_argument("--extents", type=float, nargs=3, metavar=("X", "Y", "Z"))
    size.add_argument("--longest", type=float)
    arguments = parser.parse_args()
    scaled_copy(arguments.source, arguments.target, arguments.extents, arguments.longest)
    print(f"wrote {arguments.target}")


if __name__ == "__main__":
    main()
