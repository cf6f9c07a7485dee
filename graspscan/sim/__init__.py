"""Grasps tested in a physics simulator (MuJoCo): ``graspscan simulate`` and ``simulate_grasps``.

``settings`` pins and records every setting (and the protocols' presets),
``scene`` builds the object and four fingertips in MuJoCo, ``preload`` finds
the forces each row is squeezed with, ``squeeze`` presses and corrects the
set-points until the contact forces match, ``disturb`` pushes and twists the
squeezed object and grades the largest load held, ``trial`` runs one row,
``columns`` lists what is written, and ``run`` chooses the rows, runs them
on the worker pool and writes the output.
"""
