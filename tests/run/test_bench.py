"""graspscan bench: the Table 1 experiment's JSON has every figure, consistent."""

import json

import pytest

from graspscan.cli import app

from tests.common import BOX, MESHES, invoke, one_error_line, runner

L_PRISM = MESHES / "l_prism.stl"

OBJECT_FIELDS = {
    "name", "grasps", "unfiltered_s", "filtered_s", "speedup", "solutions", "false_positives",
    "specificity", "filter_us_per_query", "exact_us_per_query", "mismatches",
    "filtered_clarabel_s", "exact_us_per_survivor", "exact_us_per_survivor_clarabel", "to_clarabel", "clarabel_mismatches",
}


@pytest.mark.subprocess
def test_bench_json_and_markdown_hold_consistent_figures(tmp_path):
    report_path, table_path = tmp_path / "bench.json", tmp_path / "bench.md"
    result = runner.invoke(
        app,
        ["bench", str(L_PRISM), "-n", "24", "--grasps", "3000", "--workers", "2", "--seed", "4",
         "--json", str(report_path), "--markdown", str(table_path)],
    )
    assert result.exit_code == 0, result.output
    assert "mismatches between the pipelines: 0" in result.output
    report = json.loads(report_path.read_text())
    assert set(report["machine"]) >= {"cpu", "cores", "python", "numpy", "clarabel", "graspscan"}
    assert report["parameters"]["grasps"] == 3000 and report["parameters"]["n"] == 24
    (row,) = report["objects"]
    assert OBJECT_FIELDS <= set(row) and OBJECT_FIELDS - {"name"} <= set(report["average"])
    assert row["name"] == "l_prism" and row["grasps"] == 3000 and row["mismatches"] == 0
    assert row["solutions"] + row["false_positives"] == row["filtered_exact_checks"]
    assert row["solutions"] == row["unfiltered_solutions"]
    non_closure = row["grasps"] - row["solutions"]
    assert abs(row["specificity"] - row["rejected_by_filter"] / non_closure) < 1e-12
    assert row["rejected_by_filter"] + row["filtered_exact_checks"] == row["grasps"]
    assert abs(row["speedup"] - row["unfiltered_s"] / row["filtered_s"]) < 1e-9
    assert row["filter_us_per_query"] > 0 and row["exact_us_per_query"] > 0
    # both exact methods: the same grasps; auto leaves a share of the survivors to Clarabel
    assert row["clarabel_mismatches"] == 0 and 0.0 <= row["to_clarabel"] <= 1.0
    assert row["filtered_clarabel_s"] > 0 and row["exact_us_per_survivor_clarabel"] > 0
    markdown = table_path.read_text()
    assert markdown.startswith("| Object |") and "| l_prism |" in markdown and "| Avg. |" in markdown


def test_bench_rejects_grasps_and_full_together():
    result = runner.invoke(app, ["bench", str(L_PRISM), "--grasps", "10", "--full"])
    assert result.exit_code == 2


def test_bench_runs_on_a_mesh_that_is_not_bundled(tmp_path):
    """Regression: an unbundled mesh got normals 'auto' and failed ('normals must be one of face, smooth')."""
    import trimesh

    wedge = tmp_path / "wedge.obj"
    trimesh.creation.cylinder(radius=1.0, height=0.5, sections=5).export(wedge)
    result = runner.invoke(app, ["bench", str(wedge), "-n", "10", "--grasps", "150", "--workers", "1"])
    assert result.exit_code == 0, result.output
    assert "wedge" in result.output and "mismatches between the pipelines: 0" in result.output


def test_bench_ran_the_whole_benchmark_then_failed_on_its_output_path(tmp_path, monkeypatch):
    """bench --json /nonexistent/x.json benched every object, then said it cannot write: now said first, no work done."""
    from graspscan.run import benchmark

    def no_work(*args, **kwargs):
        raise AssertionError("an object was benched before the output paths were checked")

    monkeypatch.setattr(benchmark, "bench_object", no_work)
    for option, name in (("--json", "x.json"), ("--markdown", "x.md")):
        one_error_line(invoke("bench", BOX, "-n", 6, "--grasps", 10, option, tmp_path / "nowhere" / name),
                       "cannot write", "does not exist")
    one_error_line(invoke("bench", BOX, "-n", 6, "--grasps", 10, "--json", tmp_path / "same", "--markdown", tmp_path / "same"),
                   "are the same file")
