"""The settings and tolerances of ``graspscan hand`` (``hand/``): the inverse kinematics' starts, steps and damping, and the acceptance tests.

Named in ``graspscan.constants`` too, the one place of graspscan's numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

@dataclass(frozen=True)
class HandTolerances:
    """A hand's fingertips on a grasp's contacts (``graspscan hand``, ``hand/``).

    Lengths marked "of R" are fractions of the finger's own fingertip radius;
    lengths in metres are converted to the model's units by the hand file's
    ``unit``.
    """

    #: A grasp is reached only when every fingertip centre is within this
    #: times its finger's radius R of its target p - R n.
    centre: float = 0.1

    #: ... each pad's outward direction within this many degrees of the
    #: contact's inward normal n (the direction the fingertip pushes) ...
    pad_angle_deg: float = 45.0

    #: ... and no hand collision geom sinks deeper than this (metres) into the
    #: object's collision shape or into a non-adjacent hand geom
    #: (``mj_geomDistance``), in the grasp pose and in the pre-grasp pose.
    penetration_m: float = 1e-3

    #: The pre-grasp pose: every fingertip centre moved this far (metres) out
    #: along -n from its grasp target.
    pregrasp_m: float = 0.02

    #: Inverse kinematics aims tighter than the acceptance test, so that the
    #: re-check from the stored pose passes by a margin: centres within this
    #: times R ...
    aim_centre: float = 0.01

    #: ... and pad directions within this many degrees of n (no pull on a pad
    #: inside it: the pad term of the least squares is zero there) ...
    aim_pad_angle_deg: float = 30.0

    #: ... and the collision term pushes geoms apart until they are at most this
    #: deep (metres) in each other: touching is allowed, the tolerance is not spent.
    aim_penetration_m: float = 2e-4

    #: A run has met its aims once its pads are within this many degrees and
    #: its overlaps within this depth (metres): the pad and collision terms
    #: approach the edges of their dead zones from outside and never quite
    #: reach them, so the run stops a little past them, still well inside the
    #: acceptance test.
    met_pad_angle_deg: float = 35.0
    met_penetration_m: float = 5e-4

    #: Joint and tendon limits hold to this (radians, or model units for slide
    #: joints and tendon lengths): every step stays inside them exactly, and
    #: this covers the rounding of q + dq.
    limit: float = 1e-9

    #: ``hand_max_grip``: a joint this close to a limit (radians, or model
    #: units) sits on it, and the limit may bear load.
    limit_active: float = 1e-6

    #: The bounded step's active-set method: a step shorter than this (in the
    #: problem's scaled variables) is zero, a multiplier above -this is
    #: non-negative, a constraint row whose change along the step is below this
    #: does not block it.
    active_set: float = 1e-12

    #: The active-set method's working set has dependent rows when a pivot of
    #: its multipliers' system, squared, is at most this times that system's
    #: largest diagonal entry (rounding level): the set is then started afresh.
    dependent_rows: float = 1e-13


tol_hand = HandTolerances()


#: Inverse kinematics from this many seeded root poses per finger assignment,
#: each run for at most HAND_MAX_ITERATIONS damped least-squares steps (the
#: grasp pose and its pre-grasp pose together).
HAND_STARTS = 16
HAND_MAX_ITERATIONS = 200

#: A start stops early, at a local minimum or against a limit, once its cost
#: falls by less than HAND_STALL_FRACTION per step over its last HAND_STALL_STEPS
#: taken steps, or falls so slowly that at that pace it would not come down to
#: the cost of one centre missing by its tolerance within HAND_PATIENCE more
#: steps, or its damping has grown past HAND_MAX_DAMPING.
HAND_STALL_STEPS = 6
HAND_STALL_FRACTION = 1e-3
HAND_PATIENCE = 30

#: Marquardt's damping (times the diagonal of J^T J): its first value and its
#: floor, which keeps a step's problem strictly convex where J^T J is singular
#: (more joints than the targets pin down).
HAND_FIRST_DAMPING = 1e-2
HAND_LEAST_DAMPING = 1e-6
HAND_MAX_DAMPING = 1e6

#: One step moves no joint by more than HAND_STEP_ANGLE radians, the root by no
#: more than HAND_STEP_ANGLE radians of rotation, and no slide joint or root
#: translation by more than HAND_STEP_LENGTH times the hand's size: inside the
#: region where the linearised kinematics hold.
HAND_STEP_ANGLE = 1.0
HAND_STEP_LENGTH = 0.5

#: The weight of a pad's angle past ``tol_hand.aim_pad_angle_deg`` (per radian)
#: and of a collision depth past ``tol_hand.aim_penetration_m`` (per fingertip
#: radius), against a centre miss of one fingertip radius.
HAND_PAD_WEIGHT = 0.5
HAND_COLLISION_WEIGHT = 4.0

#: A hand more than this many times the object's size, or less than its
#: inverse, is refused: a unit mismatch between the hand file's ``unit`` and
#: the object's (a model in millimetres called metres is 1000 times too big).
HAND_SIZE_RATIO = 100.0

#: Grasps per task of ``graspscan hand``'s worker processes, and the rows read
#: and written at a time when every row of a run is reached (its memory bound).
HAND_BATCH = 4
HAND_ROWS_PER_BLOCK = 1024

#: The seed of the random root starts (each grasp's stream is this and its ids).
HAND_SEED = 0
