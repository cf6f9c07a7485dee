"""The positive-span filter: the paper's necessary condition for force closure (§3-§5), compiled.

One implementation, per grasp, in numba-compiled functions that follow the
paper section by section; run uncompiled (``NUMBA_DISABLE_JIT=1``, or
``filter_reasons_reference``) they are the readable reference.

- ``vectors``: small vector helpers and the ``kernel`` / ``hot`` decorators;
- ``force``: test 1, the force space (§4, Proposition 3.3);
- ``torque_sets``: the torque sets of §5 and the case analysis of §5.1, §5.2;
- ``torque``: tests 2 to 5, the torque space about each contact (§3.1, §5.1);
- ``grasp``: one grasp through the five tests in order, the tolerances;
- ``chunks``: unranking and the chunk loops (the worker's entry points);
- ``reasons``: the Python-facing functions (validated input, ``mu``).
"""

from .chunks import (
    reasons_of_grasps,
    reasons_of_rank_array,
    reasons_of_ranks,
    survivors_of_rank_array,
    survivors_of_ranks,
)
from .grasp import filter_tolerances
from .reasons import (
    filter_reasons,
    filter_reasons_reference,
    five_test_outcomes,
    friction_half_angle,
    positive_span_filter,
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
