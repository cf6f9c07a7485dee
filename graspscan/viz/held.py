"""The picture of a simulated run: held share and mean ``sim_max_load`` by decile of each quality measure.

``graspscan show RUN.sim.parquet --png held.png``: one column per quality
column the file has (``analysis.prediction.MEASURES``), the rows with a
verdict in ten groups by it (``prediction.deciles``); the top plot gives
each group's held share with its 95% Wilson interval, the bottom its mean
``sim_max_load``, each titled with the measure's AUC for ``sim_held``. A
measure that predicts holding climbs from left to right (``mu_min``, where
less is better, falls).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import OutputError
from .picture import load_matplotlib

__all__ = ["is_simulated", "render_held_png"]


def is_simulated(schema) -> bool:
    """Whether a grasps file has ``graspscan simulate``'s verdicts."""
    return "sim_held" in schema.names and "sim_status" in schema.names


def render_held_png(path_in: str | os.PathLike, png: str | os.PathLike, dpi: int = 120) -> Path:
    """Draw the held picture of a simulated grasps file (module docstring) to ``png``.

    Raises
    ------
    OutputError
        The file has no verdict, or no quality column to draw against.
    """
    import pyarrow.parquet as pq

    from ..analysis.prediction import MEASURES, auc, deciles, oriented
    from ..io.files import write_atomically

    path_in = Path(path_in)
    table = pq.read_table(path_in)
    ok = np.array(table.column("sim_status").to_pylist()) == "ok"
    measures = [m for m in MEASURES if m in table.column_names]
    if not ok.any():
        raise OutputError(f"{path_in.name} has no simulated verdict (every row has a status): nothing to draw")
    if not measures:
        raise OutputError(f"{path_in.name} has none of {', '.join(MEASURES)} to draw holding against")
    held = np.array(table.column("sim_held").to_pylist(), dtype=object)[ok].astype(bool)
    loads = np.array(table.column("sim_max_load").to_pylist(), dtype=np.float64)[ok]
    mpl = load_matplotlib()
    fig = mpl.Figure(figsize=(3.2 * len(measures), 5.6))
    mpl.Canvas(fig)
    for c, name in enumerate(measures):
        values = np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=np.float64)[ok]
        groups = deciles(values, held, loads)
        x = np.arange(1, len(groups) + 1)
        share = fig.add_subplot(2, len(measures), c + 1)
        middle = np.array([g.share for g in groups])
        share.errorbar(
            x, middle, yerr=[middle - [g.low for g in groups], [g.high for g in groups] - middle], fmt="o-", capsize=3,
            color="tab:blue",
        )
        share.set_ylim(-0.03, 1.03)
        share.set_title(f"{name}: AUC {auc(oriented(values, name), held):.2f}", fontsize=10)
        share.set_xticks(x, [f"{g.median:.2g}" for g in groups], rotation=60, fontsize=7)
        if c == 0:
            share.set_ylabel("held share (95% Wilson)")
        load = fig.add_subplot(2, len(measures), len(measures) + c + 1)
        load.plot(x, [g.mean_load for g in groups], "s-", color="tab:orange")
        load.set_xticks(x, [f"{g.median:.2g}" for g in groups], rotation=60, fontsize=7)
        load.set_xlabel(f"{name}, decile median", fontsize=9)
        if c == 0:
            load.set_ylabel("mean sim_max_load")
    fig.suptitle(f"{path_in.name}: {int(ok.sum()):,} grasps with a verdict, {int(held.sum()):,} held", fontsize=11)
    fig.tight_layout()

    def write(handle) -> None:
        fig.savefig(handle, format="png", dpi=dpi)

    return write_atomically(Path(png), write)
