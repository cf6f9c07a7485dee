"""graspscan's compiled kernels: one extension module, built ahead of time from the kernels' Python source.

``marks`` (the ``kernel`` and ``inlined`` marks: plain Python at run time),
``registry`` (the entry points and their signatures, the source files),
``build`` (numba's pycc, at build time only) and ``loader``
(``compiled_kernels``: the module, refused if missing or older than its
sources). Nothing here imports numba at run time.
"""
