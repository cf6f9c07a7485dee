"""The settings of the object's MuJoCo model and of ``graspscan simulate`` (``physics/``, ``sim/``): units, the collision shape, the pinned physics, the test.

Named in ``graspscan.constants`` too, the one place of graspscan's numbers.
"""

from __future__ import annotations

#: The mesh units ``--units`` names, in metres, and the object sizes (its
#: largest vertex-vertex distance, in metres) accepted: an object outside
#: them was most likely given in other units.
LENGTH_UNITS_M = {"m": 1.0, "cm": 0.01, "mm": 0.001}
MIN_OBJECT_SIZE_M = 0.005
MAX_OBJECT_SIZE_M = 5.0

#: A closed body of the mesh is convex, and collides as its own hull, when its
#: volume is at least this share of its convex hull's (a box cut from STL
#: floats reads 1 to 1e-7; the bundled L prism 0.78).
CONVEX_VOLUME_SHARE = 0.99

#: CoACD (the decomposition of a non-convex body into convex pieces, the
#: choice of DexGraspBench): its concavity threshold (its own default) and
#: seed. A piece whose hull holds less than COLLISION_MIN_PIECE_VOLUME of the
#: object's volume is a sliver of the cut and is dropped.
COACD_THRESHOLD = 0.05
COACD_SEED = 0
COLLISION_MIN_PIECE_VOLUME = 1e-9

#: A mesh of overlapping bodies has the mass properties of their union
#: (not the sum of the bodies'), integrated at the centres of the cells of a
#: grid with this many cells along the bounding box's longest side.
UNION_MASS_GRID_CELLS = 128

#: A contact whose point lies farther than max(OFF_SHAPE_DISTANCE_M,
#: OFF_SHAPE_DISTANCE_RADII times the fingertip radius) from the collision
#: surface, or where that surface's normal is more than OFF_SHAPE_ANGLE_DEG from
#: the contact's, is off the collision shape: a simulated fingertip there
#: would touch something else (a hull filling a concavity, a coarse piece).
OFF_SHAPE_DISTANCE_M = 2e-4
OFF_SHAPE_DISTANCE_RADII = 0.05
OFF_SHAPE_ANGLE_DEG = 5.0

#: A point within this times the collision shape's size of a piece's surface
#: is on it: its normal is the face's (the direction to the closest point is
#: rounding there).
ON_SHAPE_RELATIVE = 1e-9

# ---------------------------------------------------------------- graspscan simulate: the pinned physics and the test

#: MuJoCo's settings for a simulation whose contacts mean something (docs/simulate.md says why each):
#: elliptic cones with impratio 10 and two no-slip iterations (no creep under a
#: force friction can hold), the implicitfast integrator at 2 ms, gravity off
#: (the disturbances stand for it), and on both the object's and the fingertips'
#: geoms condim 3 (sliding friction only), solref 0.005 1 (stiff, critically
#: damped contacts, at least twice the timestep or MuJoCo raises it silently)
#: and solimp 0.95 0.99 0.0005 (a fingertip sinks about 0.3 mm at 10 N).
SIM_TIMESTEP_S = 0.002
SIM_IMPRATIO = 10.0
SIM_NOSLIP_ITERATIONS = 2
SIM_CONE = "elliptic"
SIM_INTEGRATOR = "implicitfast"
SIM_CONDIM = 3
SIM_SOLREF = (0.005, 1.0)
SIM_SOLIMP = (0.95, 0.99, 0.0005, 0.5, 2.0)

#: The fingertips: spheres of SIM_FINGER_RADIUS_M (when the run records none)
#: and SIM_FINGER_MASS_KG, each on three slide joints position-controlled at
#: SIM_STIFFNESS_N_PER_M, critically damped for the fingertip's mass; every row
#: preloaded to a largest finger force of SIM_GRIP_N. The object: SIM_MASS_KG.
SIM_FINGER_RADIUS_M = 0.008
SIM_FINGER_MASS_KG = 0.02
SIM_STIFFNESS_N_PER_M = 800.0
SIM_GRIP_N = 10.0
SIM_MASS_KG = 0.1

#: The disturbances: forces of SIM_FORCE_PER_KG times the object's mass (so
#: 1 g, standing for gravity in any direction) and torques of that force times
#: half the object's size, each for SIM_DURATION_S; a grasp holds when the
#: object shifts less than SIM_MAX_SHIFT_M and turns less than SIM_MAX_TURN_DEG
#: under every one. SIM_LOADS are the multiples sim_max_load grades. A grip more
#: than SIM_MAX_GRIP_RATIO times the force is refused unless asked for (such a
#: squeeze crushes rather than holds, and its contacts sink).
SIM_FORCE_PER_KG = 10.0
SIM_DURATION_S = 1.0
SIM_MAX_SHIFT_M = 0.02
SIM_MAX_TURN_DEG = 15.0
SIM_LOADS = (1, 2, 4, 8, 16)
SIM_MAX_GRIP_RATIO = 50.0

#: Still: the object (and each fingertip) below SIM_STILL_SPEED_M_S and
#: SIM_STILL_TURN_DEG_S for SIM_STILL_WINDOW_S. The squeeze ramps the
#: set-points over SIM_SQUEEZE_RAMP_S (a step would throw the fingertips at
#: the object: 1.9 mm deep at 10 N for a moment), then lasts until still,
#: at most SIM_SQUEEZE_MAX_S; the object moving more than SIM_SQUEEZE_MOVED_M
#: meanwhile is status "squeeze moved object". A disturbance window ends early
#: once still again, or once past a threshold.
SIM_SQUEEZE_RAMP_S = 0.05  # the set-points move from tangent to the preload's over this: no impact
SIM_STILL_SPEED_M_S = 0.001
SIM_STILL_TURN_DEG_S = 1.0
SIM_STILL_WINDOW_S = 0.05
SIM_SQUEEZE_MAX_S = 0.3
SIM_SQUEEZE_MOVED_M = 0.002

#: After the squeeze each contact must lie within SIM_CONTACT_MOVED_RADII
#: fingertip radii of the row's contact and SIM_CONTACT_TURNED_DEG of its
#: normal ("contact moved"); the read-back contact forces must match the
#: preload within SIM_FORCE_MATCH of the grip, the set-points corrected at
#: most SIM_SETPOINT_ROUNDS times ("preload not reached"); a preload whose
#: residual |G f| exceeds SIM_PRELOAD_RESIDUAL of the grip is "no equilibrium
#: preload"; penetration beyond min(SIM_PENETRATION_M, SIM_PENETRATION_RADII R)
#: is "penetration too deep".
SIM_CONTACT_MOVED_RADII = 0.25
SIM_CONTACT_TURNED_DEG = 5.0
SIM_FORCE_MATCH = 0.05
SIM_SETPOINT_ROUNDS = 6
SIM_PRELOAD_RESIDUAL = 0.01
SIM_PENETRATION_M = 0.0005
SIM_PENETRATION_RADII = 0.1

#: Rows a worker of ``simulate`` takes at a time, and the rows a whole-run
#: ``simulate --rows all`` reads and writes at a time.
SIM_BATCH = 8
SIM_ROWS_PER_BLOCK = 1024
