"""A real hand on a run's grasps: which finger goes where, and whether the hand reaches them (MuJoCo).

Modules, in the order they depend on each other:

- ``handfile``: a hand file read and checked (no MuJoCo needed);
- ``model``: the model built with ``MjSpec`` (elements removed, a free root, the object's pieces,
  fingertip probes), and ``structure``: its joints, limits, tendons, actuators and collision pairs;
- ``kinematics``: fingertip centres, pads and Jacobians; ``collisions``: ``mj_geomDistance`` of geom pairs;
- ``bounds``: the finger assignments a reach bound allows; ``starts``: the seeded root starts;
- ``bounded_step``: one damped least-squares step inside the limits; ``ik``: the inverse kinematics;
- ``checks``: the acceptance tests; ``grip``: ``hand_max_grip``; ``reach``: one grasp, start to answer;
- ``object``: the run's object and its collision shape (``physics``); ``run``: ``reach_with_hand``;
  ``files``: ``graspscan hand``; ``draw``: the hand at a row's pose, for ``show``.

MuJoCo (the ``sim`` extra) is imported by the modules that need it, when they need it: importing
this package does not.
"""
