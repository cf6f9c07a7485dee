"""Every setting of a simulation, pinned, validated once and recorded in the output's metadata.

``SimSettings`` holds the MuJoCo options, the geoms' contact parameters,
the fingertips, the preload, the disturbances and the verdict's thresholds
(defaults in ``constants``: the ``SIM_*`` group). ``sim_settings(protocol,
**given)`` starts from a protocol's preset and applies the options given:

- ``"graspscan"``: this project's settings (docs/simulate.md says why each);
- ``"dexgraspbench"``: DexGraspBench's, as its repository sets them
  (``config/task/eval.yaml`` and ``src/util/hand_util.py``,
  ``src/task/eval_func/fc_mocap.py`` of JYChen18/DexGraspBench): timestep
  4 ms, implicitfast, elliptic cones, impratio 10, two no-slip iterations,
  friction 0.6 with torsional 0.02 and condim 4 on every geom, the hand's
  geoms solref 0.005 1 and solimp 0.5 0.99 0.0001, the object's at MuJoCo's
  defaults, an object of 30 g; forces of 10 m/s^2 times the mass along +-x,
  +-y, +-z of the world (no torques), each for 2 s; held when the object
  moves less than 10 cm from where it started (rotation not checked).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

from .. import constants as c
from ..errors import InvalidInputError, OptionConflictError
from ..physics.object_model import GeomContact

__all__ = ["CONES", "INTEGRATORS", "PROTOCOLS", "SimSettings", "sim_settings"]

PROTOCOLS = ("graspscan", "dexgraspbench")
CONES = ("elliptic", "pyramidal")
INTEGRATORS = ("implicitfast", "implicit", "euler", "rk4")

#: MuJoCo's own defaults for a geom's solref and solimp (what DexGraspBench leaves on the object).
MUJOCO_DEFAULT_SOLREF = (0.02, 1.0)
MUJOCO_DEFAULT_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)


@dataclass(frozen=True)
class SimSettings:
    """A simulation's settings; lengths in metres, forces in newtons, times in seconds, angles in degrees.

    ``mu`` None stands for the run's friction; ``force`` None for
    ``SIM_FORCE_PER_KG`` times ``mass``; ``finger_radius`` None for the
    run's fingertip radius (else ``SIM_FINGER_RADIUS_M``): ``resolved``
    fills them in.
    """

    protocol: str = "graspscan"
    timestep: float = c.SIM_TIMESTEP_S
    impratio: float = c.SIM_IMPRATIO
    noslip_iterations: int = c.SIM_NOSLIP_ITERATIONS
    cone: str = c.SIM_CONE
    integrator: str = c.SIM_INTEGRATOR
    condim: int = c.SIM_CONDIM
    mu: float | None = None
    torsional_friction: float = 0.0
    solref: tuple = c.SIM_SOLREF
    solimp: tuple = c.SIM_SOLIMP
    object_solref: tuple | None = None  # None: the fingertips' (DexGraspBench leaves the object's at MuJoCo's defaults)
    object_solimp: tuple | None = None
    finger_radius: float | None = None
    finger_mass: float = c.SIM_FINGER_MASS_KG
    stiffness: float = c.SIM_STIFFNESS_N_PER_M
    grip: float = c.SIM_GRIP_N
    mass: float = c.SIM_MASS_KG
    units: str = "m"
    force: float | None = None
    duration: float = c.SIM_DURATION_S
    max_shift: float = c.SIM_MAX_SHIFT_M
    max_turn: float = c.SIM_MAX_TURN_DEG
    loads: tuple = c.SIM_LOADS
    torques: bool = True  # the six torque disturbances beside the six forces
    axes: str = "principal"  # the disturbances' axes: the object's principal axes, or the world's
    shift_from: str = "squeezed"  # the pose shift and turn are measured from: squeezed, or initial (before the squeeze)
    settle_early: bool = True  # a window ends once the object is still again
    squeeze_checks: bool = True  # the statuses squeeze moved object, contact moved, penetration too deep
    allow_strong_grip: bool = False
    coacd_threshold: float = c.COACD_THRESHOLD
    coacd_seed: int = c.COACD_SEED
    collision: str = "auto"
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        _check(self)

    def finger_contact(self, mu: float) -> GeomContact:
        """The fingertips' contact parameters at friction ``mu``."""
        return GeomContact(self.condim, (float(mu), self.torsional_friction, 0.0), tuple(self.solref), tuple(self.solimp))

    def object_contact(self, mu: float) -> GeomContact:
        """The object's contact parameters at friction ``mu``."""
        return GeomContact(
            self.condim, (float(mu), self.torsional_friction, 0.0), tuple(self.object_solref or self.solref),
            tuple(self.object_solimp or self.solimp),
        )

    def resolved(self, *, mu: float, finger_radius: float) -> SimSettings:
        """These settings with the run's friction and fingertip radius, and the force, filled in."""
        force = self.force if self.force is not None else c.SIM_FORCE_PER_KG * self.mass
        settings = replace(
            self, mu=float(mu) if self.mu is None else self.mu,
            finger_radius=float(finger_radius) if self.finger_radius is None else self.finger_radius, force=force,
        )
        ratio = settings.grip / force
        if ratio > c.SIM_MAX_GRIP_RATIO and not settings.allow_strong_grip:
            raise InvalidInputError(
                f"--grip {settings.grip:g} N is {ratio:.0f} times the disturbance's {force:.4g} N (more than "
                f"{c.SIM_MAX_GRIP_RATIO:g}): such a squeeze crushes rather than holds; give --allow-strong-grip to run it"
            )
        return settings

    @property
    def penetration_limit(self) -> float:
        """The penetration beyond which a row gets a status: min(0.5 mm, 0.1 R), metres."""
        return min(c.SIM_PENETRATION_M, c.SIM_PENETRATION_RADII * (self.finger_radius or c.SIM_FINGER_RADIUS_M))

    def describe(self) -> dict:
        """The settings as the output's metadata records them (with MuJoCo's version)."""
        from ..physics.mujoco_import import package_version

        entry = {key: (list(value) if isinstance(value, tuple) else value) for key, value in asdict(self).items()}
        entry.pop("extra")
        entry["mujoco"] = package_version("mujoco")
        entry["gravity"] = "off"
        entry["penetration_limit"] = self.penetration_limit
        return entry


def _positive(name: str, value, *, zero: bool = False) -> None:
    ok = isinstance(value, (int, float)) and math.isfinite(value) and (value >= 0 if zero else value > 0)
    if not ok:
        raise InvalidInputError(f"{name} must be a finite number {'>= 0' if zero else '> 0'}, got {value}")


def _check(s: SimSettings) -> None:
    """Refuse a setting out of range with one line naming its option."""
    if s.protocol not in PROTOCOLS:
        raise InvalidInputError(f"--protocol must be one of {', '.join(PROTOCOLS)}, got {s.protocol!r}")
    if s.cone not in CONES:
        raise InvalidInputError(f"--cone must be one of {', '.join(CONES)}, got {s.cone!r}")
    if s.integrator not in INTEGRATORS:
        raise InvalidInputError(f"--integrator must be one of {', '.join(INTEGRATORS)}, got {s.integrator!r}")
    if s.condim not in (1, 3, 4, 6):
        raise InvalidInputError(f"--condim must be 1, 3, 4 or 6, got {s.condim}")
    for name, value in (
        ("--timestep", s.timestep), ("--impratio", s.impratio), ("--finger-mass", s.finger_mass),
        ("--stiffness", s.stiffness), ("--mass", s.mass), ("--duration", s.duration), ("--max-shift", s.max_shift),
        ("--max-turn", s.max_turn),
    ):
        _positive(name, value)
    _positive("--grip", s.grip)
    for name, value in (("--mu", s.mu), ("--force", s.force), ("--finger-radius", s.finger_radius)):
        if value is not None:
            _positive(name, value, zero=name == "--mu")
    _positive("--torsional-friction", s.torsional_friction, zero=True)
    if not (isinstance(s.noslip_iterations, int) and s.noslip_iterations >= 0):
        raise InvalidInputError(f"--noslip-iterations must be a whole number >= 0, got {s.noslip_iterations}")
    for name, value, size in (("--solref", s.solref, 2), ("--solimp", s.solimp, 5)):
        if len(value) != size or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in value):
            raise InvalidInputError(f"{name} must be {size} finite numbers, got {list(value)}")
    if s.solref[0] <= 0 or s.solref[1] <= 0:
        raise InvalidInputError(f"--solref must be a time constant and a damping ratio > 0, got {list(s.solref)}")
    if not (0 < s.solimp[0] <= s.solimp[1] < 1 and s.solimp[2] > 0):
        raise InvalidInputError(f"--solimp must have 0 < dmin <= dmax < 1 and a width > 0, got {list(s.solimp)}")
    # MuJoCo mixes the two geoms' solref (equal solmix: their mean) and raises a time constant under twice the
    # timestep to that, silently: refuse it instead, so the settings recorded are the settings used
    mixed = 0.5 * (s.solref[0] + (s.object_solref or s.solref)[0])
    if mixed < 2 * s.timestep:
        raise InvalidInputError(
            f"--solref's time constant {mixed:g} s is under twice the --timestep {s.timestep:g} s (MuJoCo would raise it "
            f"to {2 * s.timestep:g} s silently): give a smaller --timestep or a larger --solref"
        )
    if not s.loads or any(not (isinstance(m, (int, float)) and m > 0) for m in s.loads) or list(s.loads) != sorted(s.loads):
        raise InvalidInputError(f"the load multiples must be increasing numbers > 0, got {list(s.loads)}")
    if s.collision not in ("auto", "hull"):
        raise InvalidInputError(f"--collision must be auto or hull, got {s.collision!r}")


def sim_settings(protocol: str = "graspscan", **given) -> SimSettings:
    """The settings of ``protocol`` with the options ``given`` (None: not given) applied.

    Raises
    ------
    InvalidInputError
        A setting out of range (one line naming its option).
    OptionConflictError
        ``--protocol dexgraspbench`` with an option its preset fixes.
    """
    options = {key: (tuple(value) if isinstance(value, list) else value) for key, value in given.items() if value is not None}
    if protocol == "dexgraspbench":
        preset = {
            "timestep": 0.004, "impratio": 10.0, "noslip_iterations": 2, "cone": "elliptic", "integrator": "implicitfast",
            "condim": 4, "mu": 0.6, "torsional_friction": 0.02, "solref": (0.005, 1.0), "solimp": (0.5, 0.99, 0.0001, 0.5, 2.0),
            "object_solref": MUJOCO_DEFAULT_SOLREF, "object_solimp": MUJOCO_DEFAULT_SOLIMP, "mass": 0.03, "duration": 2.0,
            "max_shift": 0.10, "max_turn": 180.0, "torques": False, "axes": "world", "shift_from": "initial",
            "settle_early": False, "squeeze_checks": False,
        }
        fixed = sorted(set(options) & {"timestep", "condim", "solref", "solimp", "torsional_friction", "duration"})
        if fixed:
            raise OptionConflictError(f"--protocol dexgraspbench fixes {fixed[0].replace('_', '-')}: leave --{fixed[0].replace('_', '-')} out")
        return SimSettings(protocol=protocol, **{**preset, **options})
    return SimSettings(protocol=protocol, **options)
