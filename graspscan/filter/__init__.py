"""The positive-span filter: the paper's necessary condition for force closure (§3-§5), compiled.

One implementation, per grasp, in Python functions that follow the paper
section by section; the package build compiles them into graspscan's
extension module (``compiled``), and run in the interpreter they are the
readable reference (``filter_reasons_reference``).

- ``vectors``: small vector helpers;
- ``force``: test 1, the force space (§4, Proposition 3.3);
- ``torque_sets``: the torque sets of §5 and the case analysis of §5.1, §5.2;
- ``torque``: tests 2 to 5, the torque space about each contact (§3.1, §5.1);
- ``grasp``: one grasp through the five tests in order, the tolerances;
- ``chunks``: unranking, the chunk kernel and the gathered grasps' kernel;
- ``fingers``: the pairs of contacts whose fingertips would overlap;
- ``reasons``: the Python-facing functions (validated input, ``mu``).
"""

from .grasp import filter_tolerances
from .reasons import (
    filter_reasons,
    filter_reasons_reference,
    five_test_outcomes,
    friction_half_angle,
    positive_span_filter,
    reasons_of_grasps,
    reasons_of_rank_array,
    reasons_of_ranks,
    survivors_of_rank_array,
    survivors_of_ranks,
)

__all__ = [
    "filter_reasons",
    "filter_reasons_reference",
    "filter_tolerances",
    "five_test_outcomes",
    "friction_half_angle",
    "positive_span_filter",
    "reasons_of_grasps",
    "reasons_of_rank_array",
    "reasons_of_ranks",
    "survivors_of_rank_array",
    "survivors_of_ranks",
]
