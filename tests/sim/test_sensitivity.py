"""The verdicts do not hang on the timestep: halving it changes sim_held on at most 2% of a box run's rows."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

from graspscan.sim.run import simulate_grasps
from tests.common import BOX, invoke, needs_sim

pytestmark = needs_sim


@pytest.mark.long
@pytest.mark.subprocess
def test_halving_the_timestep_changes_sim_held_on_at_most_two_percent_of_a_box_run(tmp_path):
    run = tmp_path / "box.parquet"
    assert invoke("enumerate", BOX, "-n", 16, "--friction-angle", 30, "--certificates", "-o", run, "--workers", 2, "-q").exit_code == 0
    held = {}
    for timestep in (0.002, 0.001):
        out = tmp_path / f"box.{timestep}.parquet"
        simulate_grasps(run, out, rows="all", workers=2, timestep=timestep)
        table = pq.read_table(out, columns=["sim_held", "sim_status"])
        held[timestep] = np.array(table.column("sim_held").to_pylist(), dtype=object)
    both = np.array([a is not None and b is not None for a, b in zip(held[0.002], held[0.001])])
    assert both.sum() >= 0.8 * len(both) and both.sum() > 300
    changed = np.count_nonzero(held[0.002][both] != held[0.001][both])
    assert changed <= 0.02 * both.sum(), (changed, int(both.sum()))
