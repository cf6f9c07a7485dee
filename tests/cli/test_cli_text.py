"""What a newcomer reads: help text, numbers, file extensions, sampler advice."""

from __future__ import annotations

import json
import re

import pytest
import trimesh

from graspscan.cli import app
from graspscan.cli.text import plural
from graspscan.io.contacts_file import read_contacts
from graspscan.surface.mesh import load_mesh
from graspscan.surface.sampling import facet_areas, facet_sampler_advice
from tests.common import BOX, MESHES, invoke, runner


def test_help_has_no_literal_escapes_and_whole_command_summaries():
    top = invoke("--help")
    assert top.exit_code == 0
    commands = top.output.split("Commands:")[1]
    assert {"enumerate", "bench", "sample", "check", "info", "show", "verify"} <= set(re.findall(r"^\s+(\w+)\s", commands, re.M))
    assert "..." not in commands  # no summary cut mid-sentence
    for command in ("enumerate", "show", "bench", "check", "info", "sample", "verify", "quality", "export"):
        text = invoke(command, "--help").output
        assert "\\[" not in text, command
    assert "graspscan[dask]" in invoke("enumerate", "--help").output
    assert "[MESH]..." in invoke("bench", "--help").output


def test_capital_v_prints_the_version():
    assert invoke("-V").output.startswith("graspscan ") and invoke("-V").output == invoke("--version").output


def test_counts_read_as_numbers():
    assert [plural(1, "grasp"), plural(2, "grasp"), plural(664668499500, "grasp")] == [
        "1 grasp", "2 grasps", "664,668,499,500 grasps"]


def test_progress_shows_thousands_separators(monkeypatch):
    from graspscan.cli import progress as progress_module
    from graspscan.cli.progress import enumerate_progress

    monkeypatch.setattr(progress_module, "stderr_is_terminal", lambda: True)  # the bar of a terminal
    progress = enumerate_progress()
    task = progress.add_task("enumerate", total=664668499500, found=0, rate="")
    progress.update(task, completed=150000)
    column = next(c for c in progress.columns if "task.total" in getattr(c, "text_format", ""))
    assert str(column.render(progress.tasks[task])) == "150,000/664,668,499,500"


def test_info_prints_the_full_sha256_and_json(tmp_path):
    out = tmp_path / "box.parquet"
    assert invoke("enumerate", BOX, "-n", 6, "-o", out, "--quiet", "--workers", 1).exit_code == 0
    shown = runner.invoke(app, ["info", str(out)], env={"COLUMNS": "60"})
    as_json = json.loads(invoke("info", out, "--json").output)
    assert len(as_json["mesh_sha256"]) == 64 and as_json["counts"]["grasps"] == 15
    assert "…" not in shown.output
    assert as_json["mesh_sha256"] in "".join(re.sub(r"[│\s]", "", line) for line in shown.output.splitlines())


def test_sample_to_a_txt_name_writes_text(tmp_path):
    text = tmp_path / "c5.txt"
    assert invoke("sample", BOX, "-n", 5, "-o", text).exit_code == 0
    assert text.read_text().startswith("# x y z") and len(read_contacts(text)) == 5


@pytest.mark.parametrize(
    "args",
    [
        ["sample", BOX, "-n", 5, "-o", "{tmp}/c.csv"],
        ["enumerate", BOX, "-n", 5, "-o", "{tmp}/out.csv"],
        ["enumerate", BOX, "-n", 5, "-o", "{tmp}/out"],
    ],
)
def test_an_output_name_of_another_format_is_refused(tmp_path, args):
    """Regression: -o c5.txt and -o out.csv got Parquet bytes."""
    args = [str(a).replace("{tmp}", str(tmp_path)) for a in args]
    result = runner.invoke(app, args)
    lines = result.output.strip().splitlines()
    assert result.exit_code == 1 and len(lines) == 1 and "give a name ending" in lines[0], result.output
    assert list(tmp_path.iterdir()) == []


def test_show_refuses_a_png_of_another_name(tmp_path):
    result = invoke("show", tmp_path / "whatever.parquet", "--png", tmp_path / "x.txt")
    assert result.exit_code == 1 and "--png" in result.output and not (tmp_path / "x.txt").exists()


@pytest.mark.filterwarnings("always::graspscan.surface.sampling.SamplingAdvice")  # shown by the CLI, as outside the tests
def test_facet_sampler_advice_when_facet_areas_vary_more_than_100_fold(tmp_path):
    """A 200 x 1 x 1 bar: its two end facets get a third of the contacts on 1/400 of the area."""
    assert facet_sampler_advice(load_mesh(BOX)) is None
    bar = trimesh.creation.box(extents=(200.0, 1.0, 1.0))
    path = tmp_path / "bar.stl"
    bar.export(path)
    mesh = load_mesh(path)
    areas = facet_areas(mesh)
    assert sorted(areas.round(6)) == [1.0, 1.0, 200.0, 200.0, 200.0, 200.0]
    assert facet_sampler_advice(mesh) is not None  # exactly 200-fold
    run = ["enumerate", str(path), "-n", "6", "-o", str(tmp_path / "b.parquet"), "--workers", "1"]
    result = runner.invoke(app, [*run, "-q", "--sampler", "facet"])
    assert result.exit_code == 0, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("advice: bar.stl: facet areas vary 200-fold") and "--sampler area" in lines[0]
    for sampler in ([], ["--sampler", "area"], ["--sampler", "auto"]):  # auto, the default, takes area here
        quiet = runner.invoke(app, [*run, *sampler])
        assert quiet.exit_code == 0 and "advice" not in quiet.stderr, quiet.stderr


@pytest.mark.parametrize("sampler", ["facet", "area"])
def test_a_seed_gives_the_same_contacts_in_any_unit_and_other_ones_for_another_face_order(sampler):
    """README: the contacts depend on the triangles and their order, not on format or unit."""
    import numpy as np

    from graspscan.surface.mesh import clean_mesh
    from graspscan.surface.sampling import sample_contacts

    mesh = load_mesh(MESHES / "l_prism.stl")
    in_mm = clean_mesh(trimesh.Trimesh(mesh.vertices * 1000.0, mesh.faces, process=False))
    a, b = sample_contacts(mesh, 100, rng=3, sampler=sampler), sample_contacts(in_mm, 100, rng=3, sampler=sampler)
    assert np.array_equal(a.faces, b.faces) and np.allclose(b.points, 1000.0 * a.points, rtol=0, atol=1e-9)
    assert np.array_equal(a.normals, b.normals)
    shuffled = clean_mesh(trimesh.Trimesh(mesh.vertices, mesh.faces[np.random.default_rng(0).permutation(len(mesh.faces))], process=False))
    c = sample_contacts(shuffled, 100, rng=3, sampler=sampler)
    assert not np.allclose(c.points, a.points)
