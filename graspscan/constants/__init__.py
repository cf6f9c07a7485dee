"""The one place for graspscan's numerical tolerances and defaults.

Tolerances are grouped by domain, one frozen object each: ``tol_filter``
(the positive-span filter), ``tol_exact`` (the exact stage and its proofs),
``tol_surface`` (meshes and contacts), ``tol_cloud`` (point clouds),
``tol_quality`` (Ferrari-Canny quality) and ``tol_hand`` (a hand on a grasp).
Every comparison against a small number in the package goes through one of
them; no other module writes a literal like ``1e-9``. The MuJoCo commands'
settings live beside the core's, in ``constants.hand`` (``graspscan hand``) and
``constants.physics`` (the object's MuJoCo model and ``graspscan simulate``),
and are named here too, so every constant is ``graspscan.constants.NAME``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: The paper's friction cone half angle (§7.2): 10 degrees, so mu = tan(10°).
DEFAULT_FRICTION_ANGLE_DEG = 10.0
DEFAULT_MU = math.tan(math.radians(DEFAULT_FRICTION_ANGLE_DEG))

#: The paper's facet sampler (§7.2) redraws a point in a facet's bounding
#: rectangle until it falls inside the facet. After this many rounds the few
#: contacts still pending are drawn by the equivalent direct method (a triangle
#: of the facet chosen by area, then a uniform barycentric point): the same
#: distribution, but a bounded loop even for a facet that fills a tiny part of
#: its rectangle. In a facet that fills a quarter of its rectangle a contact is
#: still pending after 64 rounds with probability 1e-8.
FACET_REJECTION_ROUNDS = 64

#: The largest friction coefficient accepted (a cone half angle of
#: 89.99994 degrees). Far above any physical friction, and far below where
#: the exact stage's conic program loses its precision (it fails from about
#: mu = 1e10 on the bundled box) or arctan(mu) rounds to pi/2 (mu >= 1.6e16).
MAX_MU = 1e6

#: The largest coordinate magnitude a mesh may have. Areas, volumes and
#: normals are products of up to three coordinates; this keeps them, and the
#: sums over a mesh, far inside float64 (which ends near 1.8e308). A mesh in
#: metres of anything smaller than a galaxy fits; rescale larger ones.
MAX_MESH_COORDINATE = 1e30

#: ``graspscan enumerate`` advises ``--sampler area`` when the largest planar
#: facet of a mesh is more than this many times the smallest: the facet sampler
#: (the same share of contacts on every facet) then crowds contacts onto the
#: small ones. The bundled meshes stay below 50.
FACET_AREA_SPREAD_ADVICE = 100.0

#: On a mesh of overlapping bodies, a sampled contact that lies inside another
#: body is drawn again, at most this many rounds (``surface.sampling``). Where a
#: tenth of the surface is hidden a contact is still covered after 64 rounds
#: with probability 1e-64; a mesh still short after them is refused.
COVERED_REDRAW_ROUNDS = 64

#: Ferrari-Canny quality (``quality``): the bracket [epsilon_lo, epsilon_hi]
#: is refined until (hi - lo) / hi is at most QUALITY_WIDTH, starting from
#: QUALITY_START_EDGES uniform edges per cone and stopping, whatever the
#: width, once a cone has QUALITY_MAX_EDGES edges.
QUALITY_WIDTH = 0.005
QUALITY_START_EDGES = 4
QUALITY_MAX_EDGES = 64

#: The volume bracket (``quality --volume``): the wrench space's volume
#: between the pyramids of the epsilon bracket's final edges together with
#: QUALITY_VOLUME_EDGES uniform ones per cone (volume is global: every
#: direction counts, not only the one nearest the origin).
QUALITY_VOLUME_EDGES = 8
#: Grasps per task of ``quality``'s worker processes, and the rows read and
#: written at a time by a whole-run ``quality`` (its memory bound).
QUALITY_BATCH = 32
QUALITY_ROWS_PER_BLOCK = 8192

#: The smallest extent (largest side of the bounding box) of a point cloud.
#: Normal estimation squares the cross product of two rows of a
#: neighbourhood's scatter matrix: a product of eight point spacings, which
#: must stay above float64's smallest normal number (2.2e-308). At 1e-30
#: across with a million points (spacing ~1e-33) it is ~1e-264; a 3,000-point
#: box cloud gives the same grasps at 1e-30 as at 1, and wrong normals at
#: 1e-40. Clouds beyond ``MAX_MESH_COORDINATE`` are refused like meshes.
MIN_CLOUD_EXTENT = 1e-30

#: A grasps file records its friction three times: ``mu`` and
#: ``friction_angle_deg`` in its metadata, ``mu`` in its contacts file's.
#: They agree when arctan(mu) in degrees, and the two mu, match to this
#: relative tolerance (the same float64 written twice is equal; a libm of
#: another platform may round arctan one ulp apart). A forged file differs by
#: far more.
RECORDED_FRICTION_RTOL = 1e-12


@dataclass(frozen=True)
class FilterTolerances:
    """The positive-span filter's ties (paper §4 and §5)."""

    #: A dot or triple product of unit vectors whose magnitude is at most this
    #: is treated as exactly zero (the vector lies on the plane). Decisions at
    #: such ties lean towards "passes", so the filter stays a necessary
    #: condition.
    sign: float = 1e-9

    #: Two contacts closer than this, relative to the grasp's size, are the
    #: same point: the relative position is zero and its torque set is {0}.
    #: Zero: only an exactly repeated contact (or a lever arm whose square
    #: underflows). A lever arm of 1e-10 is computed exactly (Sterbenz) and
    #: its torque set is a true fan or plane; taking it as {0} rejected
    #: grasps that a certificate proves force closure.
    coincident: float = 0.0

    #: In the force-space test, two unit normals whose cross product has
    #: magnitude at most this are parallel (or antipodal). The tangent planes
    #: and circle intersections between their cones are then too
    #: ill-conditioned to use (a 1e-16 rounding of a normal moves them by about
    #: 1e-16 / this, which must stay well below ``sign``); the test falls back
    #: to a lenient bound for that pair.
    parallel: float = 1e-6


@dataclass(frozen=True)
class ExactTolerances:
    """The exact stage: what force closure means numerically, and its solvers."""

    #: A grasp is force closure iff rank(G) = 6 and its margin exceeds this
    #: (``docs/method.md``, force closure exactly), both PROVED (``exact.certificate``). The margin is t*/mu
    #: of the exact SOCP, in [0, 1].
    margin: float = 1e-6

    #: rank(G) = 6 iff sigma_min of the normalised grasp matrix exceeds this
    #: (its sigma_max is always in [2, 4.5], so this is a relative threshold
    #: too). Far above what float64 can blur: the rigorous bracket on sigma_min
    #: is ~1e-14 wide, and a solver's equilibrium residual (~1e-9) divided by
    #: sigma_min stays below the slack it must not erase. At 1e-9 grasps with
    #: sigma_min/sigma_max ~1.2e-9, of the size of Clarabel's residual, got
    #: wrong verdicts.
    rank: float = 1e-6

    #: A margin read back from a file is the float32 of t_lo/mu, rounded to
    #: nearest (2^-24 relative): ``verify`` accepts it when it is at most
    #: this much (relative) above what the row's proof re-checked gives
    #: (the proof's bound, re-derived in numpy, may round differently by
    #: ~1e-15). A forged margin differs by far more.
    margin_record: float = 2.0**-22

    #: A force-closure margin is written as t_lo/mu once the proved bracket
    #: t_lo <= t* <= t_hi is at most this times mu wide (the float32 margin's
    #: resolution near 1); a wider bracket sends the grasp to the next solver.
    margin_gap: float = 1e-7

    #: Clarabel's duality-gap and feasibility tolerances (absolute and
    #: relative) for the margin run's solve, ...
    solver_gap: float = 1e-8

    #: ... for the verdict-only run's first solve (--no-margin: a proof of a
    #: verdict needs far less than a margin to 1e-8; that solve also stops
    #: after ``clarabel_socp.VERDICT_ITERATIONS``) ...
    solver_gap_loose: float = 1e-4

    #: ... and for the one retry, on a fresh solver with iterative refinement,
    #: of a grasp whose first solve proved no verdict.
    solver_gap_tight: float = 1e-12

    #: The proposing interior-point method leaves to Clarabel the grasps whose
    #: grasp matrix has sigma_min(G) below this times ||G||_F (its estimate
    #: 1 / ||R^-1||_F, within sqrt(6) of sigma_min): they are near ``rank``,
    #: where the verdict is a rank test, not the SOCP.
    proposer_condition: float = 1e-6

    #: The critical-friction search raises its float64 estimate of the
    #: friction a grasp's forces need by this much (relative) before the
    #: rigorous check there (``critical_kernels.upper_end``): the estimate's
    #: own rounding (about 1e-15) then never starts the check below it.
    proposer_rounding: float = 1e-12

    #: sigma_min(G~) is bounded from below by a Cholesky factorisation of
    #: G~ G~' shifted by c, just under its smallest eigenvalue: c lies this
    #: far (relative) below the computed one (``certificate``, section 2):
    #: far above the eigenvalue's rounding, and sigma_lo comes out only about
    #: half of it (relative) below sigma_min.
    sigma_shift: float = 1e-3


@dataclass(frozen=True)
class SurfaceTolerances:
    """Meshes and the contacts sampled on them."""

    #: A mesh triangle whose height (twice its area over its longest edge) is at
    #: most this times the mesh's bounding-box diagonal is degenerate: it is
    #: dropped when the mesh is loaded, and never sampled.
    degenerate_face: float = 1e-10

    #: A contact normal is unit length iff | |n| - 1 | is at most this.
    unit_normal: float = 1e-9

    #: A closed shell whose volume is at most this times the cube of its
    #: bounding-box diagonal encloses nothing: a surface of zero thickness
    #: (a sheet with both sides), whose inside is not defined. A plate 1e-3 as
    #: thick as it is wide has about 3e-4; rounding leaves ~1e-16.
    zero_thickness: float = 1e-9

    #: Two adjacent mesh faces lie in one planar facet when the far vertex of
    #: each is within this times the mesh's bounding-box diagonal of the other's
    #: plane, and a facet keeps its faces together only if all its vertices are
    #: that close to its plane. Loose enough for float32 (STL) coordinates, tight
    #: enough that a finely tessellated curved surface has no multi-face facets.
    coplanar: float = 1e-6

    #: On a mesh of several overlapping bodies, a surface point is covered (inside
    #: another body, out of a finger's reach) when the point this far outward
    #: along its face's normal, times the mesh's bounding-box diagonal, lies in
    #: another body (``bodies.py``). Far above float64 rounding at that size,
    #: far below any feature a finger could tell apart.
    covered_step: float = 1e-6

    #: A fingertip sphere of radius R resting on a contact touches the surface
    #: there, at distance R from its centre up to rounding. A surface is in the
    #: fingertip's way (``surface.reach``) only when it comes closer than R
    #: minus this times R, minus ``reach_rounding`` times the object's
    #: bounding-box diagonal (the rounding of distances at the object's scale,
    #: which matters only for a radius below about 1e-6 of the object).
    reach_touch: float = 1e-6
    reach_rounding: float = 1e-12

    #: A contact within this times the mesh's bounding-box diagonal of a face
    #: lies on it: the fingertip rests on that face (``surface.reach``).
    #: Sampled contacts lie on their face to float64 rounding (~1e-16).
    reach_on_face: float = 1e-9

    #: The closest-point search on a mesh (``surface.closest``, robust
    #: copies) prunes a face only when it is farther than the best one found
    #: by more than this (relative) on squared distances, and keeps candidate
    #: faces within twice a copy's step widened by it, plus ``closest_floor``
    #: (a length): rounding never prunes the nearest face.
    closest_slack: float = 1e-9
    closest_floor: float = 1e-12


@dataclass(frozen=True)
class CloudTolerances:
    """Point clouds: flatness, duplicates, and the normal estimator's numerics."""

    #: A point cloud is flat (all on one plane, or one line) when its
    #: thickness across its least (second least) principal direction, the
    #: square root of that covariance eigenvalue, is at most this times its
    #: largest one: there is no inside to grasp.
    flat: float = 1e-6

    #: Two cloud points closer than this times the cloud's bounding-box
    #: diagonal are the same point (a duplicated point has no neighbourhood
    #: of its own and two contacts there would be one).
    duplicate_point: float = 1e-12

    #: The smallest weight of an edge of the orientation graph (``normals``):
    #: keeps a perfectly aligned pair from weighing zero, far below any real
    #: misalignment.
    edge_weight_floor: float = 1e-9

    #: Ridge added to a local quadric fit's normal equations, relative to
    #: their trace: regularises a neighbourhood that is exactly planar or
    #: collinear without moving a well-posed fit.
    fit_ridge: float = 1e-12


@dataclass(frozen=True)
class QualityTolerances:
    """Ferrari-Canny quality (``analysis.quality``)."""

    #: Qhull's facet offsets are trusted to this times the largest wrench
    #: coordinate (Qhull's own roundoff is ~1e-14 of it); the epsilon bracket
    #: is widened by that much on each side.
    hull: float = 1e-9

    #: A new cone edge within this many radians of an existing one is the
    #: same edge (the bracket's refinement).
    same_edge_angle: float = 1e-9


tol_filter = FilterTolerances()
tol_exact = ExactTolerances()
tol_surface = SurfaceTolerances()
tol_cloud = CloudTolerances()
tol_quality = QualityTolerances()

#: The least seconds a timed round of a run's estimate counts as (a clock's resolution; it is divided by).
TIMED_ROUND_FLOOR_S = 1e-6

# --- grasp datasets (many objects in one run) ---

#: An object of at most this many chunks runs whole as one task on one worker
#: (objects side by side); a larger one is split into chunks over every worker
#: like a single-object run. Four chunks of the default 50,000 grasps is n <= 52.
SMALL_OBJECT_CHUNKS = 4

#: Robust force closure (``graspscan quality --robust S``, ``analysis.robust``):
#: the default noise of a perturbed copy of a grasp. A contact's position moves
#: by an isotropic Gaussian of standard deviation ROBUST_POSITION_NOISE times
#: the object's size (its largest vertex-vertex distance) before it is put back
#: on the surface; its normal tilts by a Gaussian angle of standard deviation
#: ROBUST_NORMAL_NOISE_DEG; mu is multiplied by exp(ROBUST_FRICTION_NOISE z),
#: z standard normal. ROBUST_SEED seeds every grasp's stream; ROBUST_Z is the
#: normal quantile of the 95% Wilson interval of p_fc.
ROBUST_POSITION_NOISE = 0.01
ROBUST_NORMAL_NOISE_DEG = 5.0
ROBUST_FRICTION_NOISE = 0.1
ROBUST_SEED = 0
ROBUST_Z = 1.959963984540054
#: ``quality --robust`` makes and decides a grasp's copies at most this many
#: at a time (a block holds ~0.1 KB of numbers a copy: memory is a few blocks
#: whatever S), and times this many before it starts, for its estimate.
ROBUST_BLOCK_COPIES = 4096
ROBUST_TIMED_COPIES = 256
#: The largest noise ``--robust`` takes (the position noise: below ``MAX_LENGTH_SHARE_OF_SIZE`` of the object's
#: size, as a fingertip's radius): a tilt of standard deviation 180 degrees already turns a normal anywhere, and a
#: friction spread of ln(MAX_MU) already sends a copy's mu past MAX_MU, or towards 0, at one standard deviation.
MAX_NORMAL_NOISE_DEG = 180.0
MAX_FRICTION_NOISE = math.log(MAX_MU)

# --------------------------------------------------------------------------
# contacts a finger can use: edge clearance, the automatic sampler, redraws

#: ``--edge-angle``'s default: an edge is sharp (no contact within the edge
#: clearance of it) when its two faces' normals differ by more than this many
#: degrees. A finely tessellated curve's edges stay far below it; the
#: coplanar faces of one facet meet at 0 degrees.
DEFAULT_EDGE_ANGLE_DEG = 20.0

#: Sharp edges are cut into pieces at most this share of the object's size long (or
#: the edge clearance, if larger) for a KD-tree of their midpoints (``surface.edges``).
SHARP_EDGE_PIECE_SHARE = 1e-3

#: ``--sampler auto`` takes the paper's facet sampler when the largest planar
#: facet's area is at most this many times the smallest's (the bundled meshes:
#: below 50), else area-uniform sampling (scans, fine or uneven triangulations,
#: where the facet sampler would crowd contacts onto the small facets): the
#: spread past which a run that names the facet sampler is advised otherwise.
AUTO_SAMPLER_FACET_SPREAD = FACET_AREA_SPREAD_ADVICE

#: Candidates that fail an admissibility test (edge clearance, reachability)
#: are drawn again, at most this many rounds, each round redrawing only those
#: still rejected. Where 5% of the surface is admissible a contact is still
#: pending after 400 rounds with probability 1e-9; a surface still short after
#: them is refused with the rejected counts.
ADMISSIBLE_REDRAW_ROUNDS = 400

#: The memory sampling takes per contact, at its peak (bytes): 132 with the
#: facet sampler, 197 with the area sampler and smooth normals, 188 with an
#: edge clearance (peak RSS over n = 1e6 .. 4e6 on the bundled box, AMD EPYC,
#: 2026-12-25), with room for other meshes. A count whose sampling would need
#: more than the machine has available is refused before any is taken.
SAMPLING_BYTES_PER_CONTACT = 250

#: A fingertip radius, approach length or edge clearance of at least this share
#: of the object's largest extent (its bounding box's longest side) is refused:
#: it is almost always a length in other units than the object's (a 20 mm
#: fingertip on a mesh in metres given as 20), and would leave (almost) no
#: contact or no grasp.
MAX_LENGTH_SHARE_OF_SIZE = 0.5

#: A largest span (``--max-span``) of at least this many times the object's
#: largest extent is refused: no grasp of the object spans more than its
#: size plus two fingertip radii, and a hand's span is within a few tens of
#: times any object it holds, so such a bound is a length in other units
#: than the object's (a 150 mm hand on a mesh in metres given as 150).
MAX_SPAN_TIMES_SIZE = 100.0

# ---------------------------------------------------------------- critical friction (enumerate --critical-friction)

#: The relative width of a grasp's proved critical-friction bracket: force
#: closure is proved at mu_min and not force closure at fl(mu_min (1 - this))
#: (``exact.critical``). Far above float32's relative spacing (6e-8), so the
#: upper end is stored exactly in the float32 column and the bracket stays
#: proved after rounding; far below any friction a planner can tell apart.
CRITICAL_FRICTION_WIDTH = 1e-4

#: A grasp still force closure at this friction (a cone half angle of 0.06
#: degrees, far below ice on ice) is not searched further: its mu_min is a
#: proved friction at or below it, with no lower end claimed
#: (``exact.critical``). Some grasps need no friction at all (two contacts on
#: each of two opposite faces whose segments cross), and below it the
#: threshold t* > mu tol_exact.margin falls under the solvers' absolute gaps.
CRITICAL_FRICTION_FLOOR = 1e-3

# Output files (io). A grasps file's rows are gathered into row groups of
# ROW_GROUP_ROWS rows, or fewer when its rows are wide, so that a group holds
# at most about ROW_GROUP_BYTES (a row of ids and a margin is 12 bytes, one
# with a certificate 108): the footer, which every reader loads whole, then
# grows by about 340 bytes per million rows, not per chunk. The writer holds
# at most one group in memory. Group boundaries fall at multiples of the group's
# rows, so a resumed run writes the same row groups as an uninterrupted one.
ROW_GROUP_ROWS = 1_000_000
ROW_GROUP_BYTES = 64 * 2**20

# Dataset runs (run.dataset). The objects table is rewritten whole, so it is
# rewritten at most every OBJECTS_TABLE_INTERVAL_S seconds (and when the run
# ends or is interrupted), not after every object: 10,000 rewrites of a
# growing table would cost the driver a time that grows as the square of the
# count. An object replacing a part that a done row describes is written at
# once, so that a kill never leaves a row describing a part it is not.
OBJECTS_TABLE_INTERVAL_S = 2.0

from .hand import (
    HandTolerances,
    tol_hand,
    HAND_STARTS,
    HAND_MAX_ITERATIONS,
    HAND_STALL_STEPS,
    HAND_STALL_FRACTION,
    HAND_PATIENCE,
    HAND_FIRST_DAMPING,
    HAND_LEAST_DAMPING,
    HAND_MAX_DAMPING,
    HAND_STEP_ANGLE,
    HAND_STEP_LENGTH,
    HAND_PAD_WEIGHT,
    HAND_COLLISION_WEIGHT,
    HAND_SIZE_RATIO,
    HAND_BATCH,
    HAND_ROWS_PER_BLOCK,
    HAND_SEED,
)  # noqa: E402  (the MuJoCo commands' settings, named here too)
from .physics import (
    LENGTH_UNITS_M,
    MIN_OBJECT_SIZE_M,
    MAX_OBJECT_SIZE_M,
    CONVEX_VOLUME_SHARE,
    COACD_THRESHOLD,
    COACD_SEED,
    COLLISION_MIN_PIECE_VOLUME,
    UNION_MASS_GRID_CELLS,
    OFF_SHAPE_DISTANCE_M,
    OFF_SHAPE_DISTANCE_RADII,
    OFF_SHAPE_ANGLE_DEG,
    ON_SHAPE_RELATIVE,
    SIM_TIMESTEP_S,
    SIM_IMPRATIO,
    SIM_NOSLIP_ITERATIONS,
    SIM_CONE,
    SIM_INTEGRATOR,
    SIM_CONDIM,
    SIM_SOLREF,
    SIM_SOLIMP,
    SIM_FINGER_RADIUS_M,
    SIM_FINGER_MASS_KG,
    SIM_STIFFNESS_N_PER_M,
    SIM_GRIP_N,
    SIM_MASS_KG,
    SIM_FORCE_PER_KG,
    SIM_DURATION_S,
    SIM_MAX_SHIFT_M,
    SIM_MAX_TURN_DEG,
    SIM_LOADS,
    SIM_MAX_GRIP_RATIO,
    SIM_SQUEEZE_RAMP_S,
    SIM_STILL_SPEED_M_S,
    SIM_STILL_TURN_DEG_S,
    SIM_STILL_WINDOW_S,
    SIM_SQUEEZE_MAX_S,
    SIM_SQUEEZE_MOVED_M,
    SIM_CONTACT_MOVED_RADII,
    SIM_CONTACT_TURNED_DEG,
    SIM_FORCE_MATCH,
    SIM_SETPOINT_ROUNDS,
    SIM_PRELOAD_RESIDUAL,
    SIM_PENETRATION_M,
    SIM_PENETRATION_RADII,
    SIM_BATCH,
    SIM_ROWS_PER_BLOCK,
)  # noqa: E402
