"""The build of graspscan's compiled kernels; everything else about the package is in pyproject.toml.

``build_ext`` compiles the kernels' Python source ahead of time into the
extension module ``graspscan.compiled._kernels`` (``graspscan/compiled/build.py``,
numba's pycc): ``pip install .``, ``pip install -e .`` and a wheel build all
run it, and nothing compiles at run time.
"""

import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

HERE = Path(__file__).resolve().parent


class build_kernels(build_ext):
    """build_ext that compiles the kernels (numba, at build time only) before linking the extension."""

    def build_extension(self, ext):
        sys.path.insert(0, str(HERE))  # this source tree's graspscan, whatever else is installed
        from graspscan.compiled.build import prepare_extension

        self.force = True  # the sources or numba may have changed since the last build: always compile afresh
        prepare_extension(self, ext)
        super().build_extension(ext)


setup(
    ext_modules=[Extension("graspscan.compiled._kernels", sources=[])],
    cmdclass={"build_ext": build_kernels},
)
