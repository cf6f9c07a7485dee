"""graspscan's files, in one place.

``schema`` (the grasps Parquet's rows), ``writer`` (writing a run's grasps and
contacts as one switch), ``metadata`` (the run's metadata, the pair check),
``readers`` (reading a run back), ``contacts_file`` (the contacts Parquet and
text files), ``paths`` (output paths, no output over an input), ``lock`` (one
writer per output) and ``files`` (atomic writes, a file's sha256).
"""
