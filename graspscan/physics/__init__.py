"""MuJoCo glue shared by the commands that simulate an object: its model and its collision shape.

``mujoco_import`` imports MuJoCo and CoACD (the ``sim`` extra) on first use,
``collision`` makes the object's collision shape (its own convex bodies, or
a CoACD decomposition cached by the mesh's sha256), ``distance`` measures a
point's signed distance to that shape and the shape's normal there, and
``object_model`` makes the object a MuJoCo body (mass, centre of mass and
inertia of the original mesh, in metres) and loads a run's mesh.
Nothing outside ``physics/``, ``sim/`` and ``hand/`` imports MuJoCo or CoACD.
"""
