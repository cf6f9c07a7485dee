"""``--by COLUMN`` on show, check --best, export and quality --top: one best-first order, named in every message."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from tests.common import BOX, invoke, one_error_line


@pytest.fixture(scope="module")
def rated(tmp_path_factory) -> Path:
    """A box run with p_fc (a few copies each): p_fc and margin order the grasps differently."""
    folder = tmp_path_factory.mktemp("by")
    run = folder / "a.parquet"
    assert invoke("enumerate", BOX, "-n", 10, "-o", run, "--workers", 1, "-q").exit_code == 0
    out = folder / "a.robust.parquet"
    result = invoke("quality", run, "--robust", 12, "--position-noise", "3%", "--workers", 1, "-q", "-o", out)
    assert result.exit_code == 0, result.output
    return out


def best_first(values: np.ndarray) -> np.ndarray:
    return np.argsort(-values, kind="stable")


def columns(path: Path):
    table = pq.read_table(path)
    ids = np.column_stack([table.column(c).to_numpy().astype(int) for c in "ijkl"])
    return ids, table.column("margin").to_numpy(), table.column("p_fc").to_numpy()


def test_the_file_orders_differently_by_p_fc_than_by_margin(rated):
    _, margin, p_fc = columns(rated)
    assert best_first(margin)[0] != best_first(p_fc)[0]


def test_show_best_by_p_fc_names_the_column_and_draws_its_best(rated, tmp_path):
    ids, margin, p_fc = columns(rated)
    result = invoke("show", rated, "--by", "p_fc", "--best", 1, "-o", tmp_path / "s.glb")
    assert result.exit_code == 0, result.output
    row = best_first(p_fc)[1]
    grasp = ", ".join(str(c) for c in ids[row])
    assert f"grasp ({grasp})" in result.output and f"best 1 of {len(ids):,} by p_fc" in result.output
    assert "by margin" not in result.output
    default = invoke("show", rated, "-o", tmp_path / "m.glb")
    top = ", ".join(str(c) for c in ids[best_first(margin)[0]])
    assert f"grasp ({top})" in default.output and "by margin" in default.output


def test_check_best_by_p_fc(rated):
    ids, _, p_fc = columns(rated)
    result = invoke("check", rated, "--best", 0, "--by", "p_fc")
    assert result.exit_code == 0, result.output
    assert f"best 0 of {len(ids):,} by p_fc" in result.output
    assert f"grasp {ids[best_first(p_fc)[0]].tolist()}" in result.output


def test_export_by_p_fc_writes_best_first_ties_in_rank_order(rated, tmp_path):
    ids, _, p_fc = columns(rated)
    out = tmp_path / "e.jsonl"
    result = invoke("export", rated, "-o", out, "--format", "jsonl", "--by", "p_fc")
    assert result.exit_code == 0 and "by p_fc, largest first" in result.output, result.output
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    order = best_first(p_fc)
    assert [[r[c] for c in "ijkl"] for r in rows] == ids[order].tolist()
    wide = tmp_path / "e.parquet"
    assert invoke("export", rated, "-o", wide, "--by", "p_fc").exit_code == 0
    table = pq.read_table(wide)
    np.testing.assert_array_equal(table.column("p_fc").to_numpy(), p_fc[order])
    np.testing.assert_array_equal(table.column("p0_x").to_numpy(), [r["p0_x"] for r in rows])
    npz = tmp_path / "e.npz"
    assert invoke("export", rated, "-o", npz, "--format", "npz", "--by", "p_fc").exit_code == 0
    np.testing.assert_array_equal(np.load(npz)["ids"], ids[order])


def test_quality_top_by_p_fc_rates_those_grasps(rated, tmp_path):
    ids, _, p_fc = columns(rated)
    out = tmp_path / "q.parquet"
    result = invoke("quality", rated, "--top", 3, "--by", "p_fc", "--workers", 1, "-o", out)
    assert result.exit_code == 0, result.output
    assert "the top by p_fc" in result.output
    rated_ids, _, _ = columns(out)
    assert rated_ids.tolist() == ids[np.sort(best_first(p_fc)[:3])].tolist()
    assert "epsilon_lo" in pq.read_schema(out).names


@pytest.mark.parametrize(
    "command",
    [
        ["show", "--best", 0],
        ["check", "--best", 0],
        ["export", "--format", "jsonl"],
        ["quality", "--top", 2, "--workers", 1],
    ],
)
def test_a_column_the_file_lacks_is_one_line_listing_its_numeric_columns(rated, tmp_path, command):
    name, *options = command
    out = tmp_path / ("o.glb" if name == "show" else "o.jsonl" if name == "export" else "o.parquet")
    args = [name, rated, *options, "--by", "mu_min"] + ([] if name == "check" else ["-o", out])
    one_error_line(invoke(*args), "--by mu_min", "margin", "p_fc", "p_fc_lo")
    assert not out.exists()


def test_mu_min_orders_smallest_first(rated, tmp_path):
    """The least friction a grasp needs is best when smallest: --best 0 --by mu_min is the smallest mu_min."""
    import shutil

    import pyarrow as pa

    table = pq.read_table(rated)
    mu_min = np.random.default_rng(2).uniform(0.05, 0.3, table.num_rows).astype(np.float32)
    with_mu = table.append_column("mu_min", pa.array(mu_min)).replace_schema_metadata(table.schema.metadata)
    path = tmp_path / "m.parquet"
    pq.write_table(with_mu, path)
    shutil.copy(rated.with_name("a.robust.contacts.parquet"), tmp_path / "m.contacts.parquet")
    ids = np.column_stack([table.column(c).to_numpy().astype(int) for c in "ijkl"])
    result = invoke("show", path, "--by", "mu_min", "-o", tmp_path / "s.glb")
    assert result.exit_code == 0, result.output
    grasp = ", ".join(str(c) for c in ids[np.argmin(mu_min)])
    assert f"grasp ({grasp})" in result.output and "by mu_min (0 = smallest)" in result.output
    out = tmp_path / "e.jsonl"
    assert "by mu_min, smallest first" in invoke("export", path, "-o", out, "--format", "jsonl", "--by", "mu_min").output
    written = [json.loads(line)["mu_min"] for line in out.read_text().splitlines()]
    assert written == sorted(written)


def test_robust_records_its_noise_and_refuses_bad_options(rated, tmp_path):
    metadata = json.loads(pq.read_schema(rated).metadata[b"graspscan"])
    robust = metadata["robust"]
    assert (robust["samples"], robust["position_noise_given"], robust["seed"], robust["surface"]) == (12, "3%", 0, "mesh")
    assert robust["position_noise"] == pytest.approx(0.03 * robust["object_size"])
    source = metadata["quality"]["source"]
    out = tmp_path / "r.parquet"
    one_error_line(invoke("quality", source, "--robust", 5, "--position-noise", "lots", "-o", out, "-q"), "--position-noise", "lots")
    one_error_line(invoke("quality", source, "--robust", 0, "-o", out, "-q"), "--robust", "got 0")
    loose = invoke("quality", source, "--seed", 3, "-o", out, "-q")
    assert loose.exit_code == 2 and "--seed" in loose.output and "--robust" in loose.output
    assert not out.exists()
