"""The codes graspscan writes: the filter's reason and the exact stage's verdict.

Both are stored as int8 columns (``reason``, ``verdict``) of labelled grasp
files, so their values are part of the file format and never change.
"""

from __future__ import annotations

from enum import IntEnum


class Reason(IntEnum):
    """Which of the paper's five tests (§3.1) rejects a grasp first.

    The force-space test (§4) runs first, then the torque-space test about
    each contact in the grasp's order (§5). With a finger radius, a grasp
    whose fingertips would overlap is skipped before them (FINGERS).
    """

    PASSED = 0  #: every test passes: the grasp may be force closure
    FORCE = 1  #: the four friction cones do not positively span R^3
    TORQUE_ABOUT_1 = 2  #: the torque sets about contact 1 do not span R^3
    TORQUE_ABOUT_2 = 3  #: ... about contact 2
    TORQUE_ABOUT_3 = 4  #: ... about contact 3
    TORQUE_ABOUT_4 = 5  #: ... about contact 4
    FINGERS = 6  #: two fingertips overlap (centres p - R n closer than 2R): not tested (``filter.fingers``)

    @classmethod
    def torque_about(cls, contact: int) -> Reason:
        """The reason of the torque test about contact ``contact`` (0 to 3)."""
        return cls(cls.TORQUE_ABOUT_1 + contact)


class Verdict(IntEnum):
    """The exact stage's verdict on a grasp, always with a proof but UNDECIDED."""

    NOT_COMPUTED = -1  #: labelled rows only: the filter rejected the grasp first
    NOT_FORCE_CLOSURE = 0  #: proved: rank deficiency, the filter's reason or a dual certificate
    FORCE_CLOSURE = 1  #: proved: forces and a bound on sigma_min (``exact.certificate``)
    UNDECIDED = 2  #: neither proof found; written as not force closure and counted
