"""One build step on top of pyproject.toml: ship the bundled meshes with the package.

``meshes/`` at the top of the repository stays the only source of the six
bundled objects. A wheel (``pip install .``, ``python -m build``) carries a
copy of them as ``graspscan/meshes/*.stl``, so that ``graspscan bench`` finds
them from any folder after a non-editable install; an editable install and a
source checkout read ``meshes/`` itself (``graspscan.bench.bundled_meshes_folder``).
"""

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py


class build_py_with_meshes(build_py):
    """build_py, then copy meshes/*.stl into the built package's meshes/ folder."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return  # an editable install reads meshes/ in the source tree
        target = Path(self.build_lib) / "graspscan" / "meshes"
        self.mkpath(str(target))
        for mesh in sorted(Path("meshes").glob("*.stl")):
            self.copy_file(str(mesh), str(target / mesh.name))


setup(cmdclass={"build_py": build_py_with_meshes})
