"""The columns ``graspscan simulate`` adds to a run's rows, and the statuses a row can have.

A row whose ``sim_status`` is ``ok`` has a verdict: ``sim_held`` and
``sim_max_load``. Any other status says why the simulation would mean
nothing for that row, and its verdict is null. Lengths are metres, angles
degrees, forces newtons.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pyarrow as pa

__all__ = ["SIM_COLUMNS", "STATUSES", "RowResult", "block_arrays"]

#: The statuses, in the order they are checked; ``ok`` has a verdict.
STATUSES = (
    "ok",
    "fingertips overlap",
    "contact off the collision shape",
    "no equilibrium preload",
    "squeeze moved object",
    "contact moved",
    "preload not reached",
    "penetration too deep",
)

#: The added columns and their Arrow types, in order.
SIM_COLUMNS = {
    "sim_held": pa.bool_(),  # null without a verdict
    "sim_max_load": pa.float32(),  # the largest multiple of the base disturbance held (0: not the base); null without a verdict
    "sim_shift": pa.float64(),  # the largest centre-of-mass shift under the base disturbances, m
    "sim_turn": pa.float64(),  # the largest turn under them, degrees
    "sim_worst": pa.string(),  # the base disturbance that moved it most (relative to --max-shift, --max-turn)
    "sim_penetration": pa.float64(),  # the deepest penetration at the row's contacts: the squeeze, the base disturbances, m
    "sim_force_err": pa.float64(),  # max_i |F_i - f_i| / grip after the squeeze
    "sim_residual": pa.float64(),  # the preload's |G f| over its largest finger force
    "sim_preload": pa.list_(pa.float64(), 12),  # the preload, contact frames (normal, u, v per contact), N
    "sim_forces": pa.list_(pa.float64(), 12),  # the contact forces read back after the squeeze, same frames, N
    "sim_cone_slack": pa.list_(pa.float64(), 4),  # mu F_n - |F_t| of each read-back force, N
    "sim_status": pa.string(),
}


@dataclass
class RowResult:
    """One row's simulation, as its columns' values."""

    status: str = "ok"
    held: bool | None = None
    max_load: float | None = None
    shift: float = float("nan")
    turn: float = float("nan")
    worst: str | None = None
    penetration: float = float("nan")
    force_err: float = float("nan")
    residual: float = float("nan")
    preload: np.ndarray = field(default_factory=lambda: np.full(12, np.nan))
    forces: np.ndarray = field(default_factory=lambda: np.full(12, np.nan))
    cone_slack: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))


def _fixed_list(rows: list[np.ndarray], size: int) -> pa.Array:
    flat = np.concatenate([np.asarray(r, dtype=np.float64).reshape(size) for r in rows]) if rows else np.empty(0)
    return pa.FixedSizeListArray.from_arrays(pa.array(flat, type=pa.float64()), size)


def block_arrays(results: list[RowResult]) -> dict[str, pa.Array]:
    """The added columns of a block of rows."""
    return {
        "sim_held": pa.array([r.held for r in results], type=pa.bool_()),
        "sim_max_load": pa.array([r.max_load for r in results], type=pa.float32()),
        "sim_shift": pa.array([r.shift for r in results], type=pa.float64()),
        "sim_turn": pa.array([r.turn for r in results], type=pa.float64()),
        "sim_worst": pa.array([r.worst for r in results], type=pa.string()),
        "sim_penetration": pa.array([r.penetration for r in results], type=pa.float64()),
        "sim_force_err": pa.array([r.force_err for r in results], type=pa.float64()),
        "sim_residual": pa.array([r.residual for r in results], type=pa.float64()),
        "sim_preload": _fixed_list([r.preload for r in results], 12),
        "sim_forces": _fixed_list([r.forces for r in results], 12),
        "sim_cone_slack": _fixed_list([r.cone_slack for r in results], 4),
        "sim_status": pa.array([r.status for r in results], type=pa.string()),
    }
