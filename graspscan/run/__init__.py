"""Whole runs: every grasp of a contact set, in chunks, on an executor.

``chunk`` is the chunk worker (filter, then the exact stage), ``enumeration``
plans the chunks and gathers their results, ``executors`` and ``dask`` run
chunks in processes or on a Dask cluster, ``checkpoint`` makes runs
resumable, ``options`` holds a run's parameters (sampling, exact stage,
rows, execution, checkpoint), ``request`` turns a command's options into a
written run, ``bench`` is the paper's Table 1 experiment and ``bench_run``
runs it over the objects of ``graspscan bench``.
"""
