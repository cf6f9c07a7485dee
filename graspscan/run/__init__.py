"""Whole runs: every grasp of a contact set, in chunks, on an executor.

``chunk`` is the chunk worker (filter, then the exact stage), ``enumeration``
plans the chunks and gathers their results, ``executors`` and ``dask`` run
chunks in processes or on a Dask cluster, ``checkpoint`` makes runs
resumable, ``request`` turns a command's options into a written run, and
``bench`` is the paper's Table 1 experiment.
"""
