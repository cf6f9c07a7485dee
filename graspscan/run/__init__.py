"""Whole runs: every grasp of a contact set, in chunks, on an executor.

``driver`` is the one way through a run of one object (``run_enumerate``:
its record in, its pair of files out; ``pair_run`` writes it, ``rated`` with
its quality), ``dataset`` the same for many objects. ``object_contacts``
draws a run's contacts, ``checks`` refuses a run before any work, ``wording``
says what a run did. ``chunk`` is the chunk worker (filter, then the exact
stage; ``chunk_result`` its rows, ``label_sample`` a labelled run's sample),
``enumeration`` plans the chunks and gathers their results, ``executors``
and ``dask`` run chunks in processes or on a Dask cluster, ``checkpoint``
makes runs resumable. ``paper_table`` is the paper's Table 1 experiment and
``benchmark`` runs it over the objects of ``graspscan bench``. A run's
parameters are its record (``graspscan.record``).
"""
