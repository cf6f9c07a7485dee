"""The positive-span filter: the paper's necessary condition for force closure (§3-§5).

``force`` is the force-space test (§4, Proposition 3.3), ``torque`` the four
torque-space tests (§5), ``reasons`` runs them in the paper's order and names
the first that rejects a grasp.
"""

from .reasons import (
    PASSED,
    REJECTED_BY_FORCE,
    REJECTED_BY_TORQUE_ABOUT,
    filter_reasons,
    filter_reasons_reference,
    five_test_outcomes,
    friction_half_angle,
    positive_span_filter,
    reasons_of,
    reference_reason,
)
from .kernels import filter_tolerances, reasons_of_rank_array, survivors_of_rank_array, survivors_of_ranks

__all__ = [
    "PASSED",
    "REJECTED_BY_FORCE",
    "REJECTED_BY_TORQUE_ABOUT",
    "filter_reasons",
    "filter_reasons_reference",
    "five_test_outcomes",
    "friction_half_angle",
    "positive_span_filter",
    "reasons_of",
    "reference_reason",
]
