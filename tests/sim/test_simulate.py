"""``graspscan simulate`` and ``simulate_grasps``: rows chosen, columns written, the same bytes, bad input, Ctrl-C."""

from __future__ import annotations

import sys

import numpy as np
import pyarrow.parquet as pq
import pytest

from graspscan.io.lock import lock_path_for
from graspscan.sim.columns import SIM_COLUMNS, STATUSES
from tests.common import BOX, MESHES, interrupted_command_leaves_nothing, invoke, needs_sim, one_error_line

pytestmark = needs_sim


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A box run of 10 contacts with certificates (7 force-closure grasps), in metres (2 x 1.4 x 1 m)."""
    folder = tmp_path_factory.mktemp("box")
    path = folder / "box.parquet"
    assert invoke("enumerate", BOX, "-n", 10, "--certificates", "-o", path, "--workers", 1, "-q").exit_code == 0
    return path


def simulated(path):
    """The output's rows and its metadata (read as every graspscan reader reads it)."""
    from graspscan.io.metadata import read_run_metadata

    return pq.read_table(path), read_run_metadata(path)


def test_the_top_rows_get_the_sim_columns_and_a_summary(run, tmp_path):
    out = tmp_path / "box.sim.parquet"
    result = invoke("simulate", run, "--top", 3, "-o", out, "--workers", 1)
    assert result.exit_code == 0, result.output
    assert "simulated 3 grasps (the top by margin)" in result.output and f"wrote {out}" in result.output
    assert "simulate 3/3 (100.0%)" in result.output and "\r" not in result.output  # plain progress lines off a terminal
    table, metadata = simulated(out)
    assert table.num_rows == 3 and list(table.column_names[-len(SIM_COLUMNS):]) == list(SIM_COLUMNS)
    assert all(table.schema.field(name).type == kind for name, kind in SIM_COLUMNS.items())
    source = pq.read_table(run)
    margins = source.column("margin").to_numpy()
    assert sorted(table.column("margin").to_numpy()) == sorted(np.sort(margins)[-3:])  # the three best, in rank order
    assert set(table.column("sim_status").to_pylist()) <= set(STATUSES)
    settings = metadata["simulate"]["settings"]
    assert settings["mujoco"] and settings["timestep"] == 0.002 and settings["solref"] == [0.005, 1.0]
    assert metadata["simulate"]["selection"]["by"] == "margin"
    assert (tmp_path / "box.sim.contacts.parquet").read_bytes() == (run.parent / "box.contacts.parquet").read_bytes()


def test_the_top_rows_of_a_run_or_of_a_quality_file_are_a_file_every_reader_takes(run, tmp_path):
    """Regression: ``simulate --top K`` kept the run's counts (or a quality file's selection) beside K rows, so
    ``info``, ``show``, ``export`` and every other reader refused its output as contradicting itself."""
    rated = tmp_path / "box.quality.parquet"
    assert invoke("quality", run, "--top", 5, "-o", rated, "--workers", 1, "-q").exit_code == 0
    for source in (run, rated):
        out = tmp_path / f"{source.stem}.sim.parquet"
        assert invoke("simulate", source, "--top", 2, "-o", out, "--workers", 1, "-q").exit_code == 0
        result = invoke("info", out)
        assert result.exit_code == 0, result.output
        assert invoke("export", out, "-o", tmp_path / f"{source.stem}.wide.parquet").exit_code == 0


def test_force_closure_rows_are_squeezed_with_their_proofs(run, tmp_path):
    out = tmp_path / "all.parquet"
    assert invoke("simulate", run, "--rows", "all", "-o", out, "--workers", 1, "-q").exit_code == 0
    table, metadata = simulated(out)
    assert table.num_rows == pq.read_metadata(run).num_rows
    residual = np.array(table.column("sim_residual").to_pylist())
    assert np.all(residual < 1e-6)  # a proof's internal forces: in equilibrium
    preload = np.array(table.column("sim_preload").to_pylist()).reshape(-1, 4, 3)
    proofs = np.array(table.column("forces").to_pylist()).reshape(-1, 4, 3)
    scale = np.linalg.norm(preload, axis=2).max(axis=1)
    assert scale == pytest.approx(10.0)  # the largest finger force is the grip
    assert preload == pytest.approx(proofs * (10.0 / np.linalg.norm(proofs, axis=2).max(axis=1))[:, None, None])
    statuses = np.array(table.column("sim_status").to_pylist())
    assert set(statuses) <= {"ok", "penetration too deep"}
    forces = np.array(table.column("sim_forces").to_pylist()).reshape(-1, 4, 3)
    assert np.linalg.norm(forces - preload, axis=2).max() <= 0.05 * 10.0  # read back within 5% of the grip
    assert np.array(table.column("sim_force_err").to_pylist()).max() <= 0.05
    penetration = np.array(table.column("sim_penetration").to_pylist())
    assert (penetration[statuses == "ok"] <= 5e-4).all() and (penetration[statuses != "ok"] > 5e-4).all()
    held = table.column("sim_held").to_pylist()
    assert all((h is None) == (s != "ok") for h, s in zip(held, statuses))
    assert metadata["simulate"]["verdicts"] == int((statuses == "ok").sum())


@pytest.mark.subprocess
def test_the_same_bytes_with_one_and_two_workers(run, tmp_path):
    one, two = tmp_path / "one.parquet", tmp_path / "two.parquet"
    assert invoke("simulate", run, "--rows", "all", "-o", one, "--workers", 1, "-q").exit_code == 0
    assert invoke("simulate", run, "--rows", "all", "-o", two, "--workers", 2, "-q").exit_code == 0
    assert one.read_bytes() == two.read_bytes()


def test_a_missing_sim_extra_is_one_line_naming_it(run, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    one_error_line(invoke("simulate", run, "--top", 1, "-o", tmp_path / "o.parquet"), "pip install graspscan[sim]")
    assert not (tmp_path / "o.parquet").exists()


def test_a_grasps_file_without_its_contacts_is_one_line(run, tmp_path):
    lonely = tmp_path / "lonely.parquet"
    lonely.write_bytes(run.read_bytes())
    one_error_line(invoke("simulate", lonely, "--top", 1, "-o", tmp_path / "o.parquet"), "contacts")


@pytest.mark.parametrize(
    "options, words",
    [
        (["--grip", "-1"], "--grip"),
        (["--units", "mm"], "--units"),  # the box is 2.4 mm across in mm
        (["--solref", "0.003", "1"], "--timestep"),
        (["--grip", "60"], "--allow-strong-grip"),  # 60 times the disturbance's 1 N
        (["--mass", "0"], "--mass"),
    ],
)
def test_bad_settings_are_one_line(run, tmp_path, options, words):
    one_error_line(invoke("simulate", run, "--top", 1, "-o", tmp_path / "o.parquet", *options), words)
    assert not (tmp_path / "o.parquet").exists() and not lock_path_for(tmp_path / "o.parquet").exists()


def test_the_rows_must_be_chosen(run, tmp_path):
    result = invoke("simulate", run, "-o", tmp_path / "o.parquet")
    assert result.exit_code == 2 and "--rows all" in result.output


def test_labelled_rows_get_the_same_preload_rule(tmp_path):
    """Rows that are not force closure are preloaded with their least-residual forces, or get a status."""
    path = tmp_path / "labelled.parquet"
    assert invoke("enumerate", BOX, "-n", 6, "--all-grasps", "-o", path, "--workers", 1, "-q").exit_code == 0
    out = tmp_path / "labelled.sim.parquet"
    assert invoke("simulate", path, "--rows", "all", "-o", out, "--workers", 1, "-q").exit_code == 0
    table, metadata = simulated(out)
    verdicts = table.column("verdict").to_numpy()
    statuses = np.array(table.column("sim_status").to_pylist())
    residual = np.array(table.column("sim_residual").to_pylist())
    assert np.all((statuses == "no equilibrium preload") == (residual > 0.01))
    assert not (statuses[verdicts == 1] == "no equilibrium preload").any()
    assert (statuses[verdicts != 1] == "no equilibrium preload").any()
    assert metadata["simulate"]["statuses"] == {s: int((statuses == s).sum()) for s in set(statuses)}


def test_contacts_in_a_filled_concavity_are_off_the_collision_shape(tmp_path):
    """On the L prism's inner faces: on the shape with its decomposition, off it with one hull."""
    contacts = tmp_path / "inner.txt"
    # two on each inner face (x = -0.2 and y = -0.2) and a pair on the outer faces, inward normals
    contacts.write_text("\n".join([
        "-0.2 0.5 0.2 -1 0 0", "-0.2 0.5 -0.2 -1 0 0", "0.5 -0.2 0.2 0 -1 0", "0.5 -0.2 -0.2 0 -1 0",
        "-1 0.5 0 1 0 0", "0.5 -1 0 0 1 0",
    ]) + "\n")
    path = tmp_path / "inner.parquet"
    assert invoke("enumerate", "--contacts", contacts, "--friction-angle", 30, "-o", path, "--workers", 1, "-q").exit_code == 0
    for method, off in (("auto", False), ("hull", True)):
        out = tmp_path / f"{method}.parquet"
        result = invoke("simulate", path, "--rows", "all", "--mesh", MESHES / "l_prism.stl", "--collision", method, "-o", out, "--workers", 1, "-q")
        assert result.exit_code == 0, result.output
        table, _ = simulated(out)
        assert table.num_rows > 0
        statuses = set(table.column("sim_status").to_pylist())
        assert ("contact off the collision shape" in statuses) == off


def test_dump_xml_writes_the_rows_scene_with_its_keyframes(run, tmp_path):
    import mujoco

    out = tmp_path / "box.sim.parquet"
    result = invoke("simulate", run, "--dump-xml", 2, "-o", out)
    assert result.exit_code == 0, result.output
    xml = tmp_path / "box.sim.row2.xml"
    assert xml.exists() and not out.exists()
    model = mujoco.MjModel.from_xml_path(str(xml))
    assert model.nkey == 2 and [model.key(k).name for k in range(2)] == ["start", "squeezed"]
    assert model.opt.timestep == 0.002 and model.opt.noslip_iterations == 2 and model.opt.impratio == 10
    one_error_line(invoke("simulate", run, "--dump-xml", 10_000, "-o", out), "--dump-xml")


def test_dexgraspbench_protocol_takes_its_settings(run, tmp_path):
    out = tmp_path / "dgb.parquet"
    assert invoke("simulate", run, "--top", 2, "--protocol", "dexgraspbench", "-o", out, "--workers", 1, "-q").exit_code == 0
    table, metadata = simulated(out)
    settings = metadata["simulate"]["settings"]
    assert (settings["timestep"], settings["condim"], settings["mass"], settings["mu"]) == (0.004, 4, 0.03, 0.6)
    assert settings["torques"] is False and settings["max_shift"] == 0.1
    assert not any(worst and worst.startswith("torque") for worst in table.column("sim_worst").to_pylist())
    result = invoke("simulate", run, "--top", 2, "--protocol", "dexgraspbench", "--timestep", "0.001", "-o", out)
    assert result.exit_code == 2


@pytest.mark.subprocess
def test_an_output_another_run_writes_is_refused(run, tmp_path):
    from tests.io.test_writers import held_by_another_process

    out = tmp_path / "locked.parquet"
    with held_by_another_process(out) as pid:
        one_error_line(invoke("simulate", run, "--top", 1, "-o", out, "--workers", 1), "being written by another graspscan run", f"pid {pid}")
    assert not out.exists()


def test_an_interrupt_leaves_nothing(run, tmp_path, monkeypatch):
    from graspscan.sim import trial

    calls = []
    simulate_row = trial.simulate_row

    def interrupted(scene, task):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return simulate_row(scene, task)

    monkeypatch.setattr(trial, "simulate_row", interrupted)
    out = tmp_path / "out" / "o.parquet"
    out.parent.mkdir()
    result = invoke("simulate", run, "--rows", "all", "-o", out, "--workers", 1, "-q")
    assert result.exit_code == 130 and "interrupted" in result.output
    assert list(out.parent.iterdir()) == []


@pytest.mark.subprocess
def test_ctrl_c_stops_the_workers_and_leaves_nothing(tmp_path):
    big = tmp_path / "big.parquet"
    assert invoke("enumerate", BOX, "-n", 20, "--certificates", "-o", big, "--workers", 1, "-q").exit_code == 0  # far longer to simulate than the wait
    out = tmp_path / "out" / "o.parquet"
    out.parent.mkdir()
    interrupted_command_leaves_nothing(["simulate", big, "--rows", "all", "-o", out, "--workers", 2, "-q"], out)


def test_a_dataset_part_is_simulated_like_a_file(tmp_path):
    folder = tmp_path / "meshes"
    folder.mkdir()
    (folder / "box.stl").write_bytes(BOX.read_bytes())
    dataset = tmp_path / "grasps"
    assert invoke("enumerate", folder, "-n", 10, "-o", dataset, "--workers", 1, "-q").exit_code == 0
    part = dataset / "object=box" / "part-00000.parquet"
    out = tmp_path / "part.sim.parquet"
    result = invoke("simulate", part, "--top", 2, "-o", out, "--workers", 1, "-q")
    assert result.exit_code == 0, result.output
    assert simulated(out)[0].num_rows == 2


def test_show_draws_holding_by_decile_of_each_quality_column(run, tmp_path):
    out = tmp_path / "box.sim.parquet"
    assert invoke("simulate", run, "--rows", "all", "-o", out, "--workers", 1, "-q").exit_code == 0
    picture = tmp_path / "held.png"
    result = invoke("show", out, "--png", picture)
    assert result.exit_code == 0, result.output
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"wrote {picture}" in result.output
    grasp = tmp_path / "grasp.png"
    result = invoke("show", out, "--best", 0, "--png", grasp)  # one grasp, as for any run
    assert result.exit_code == 0 and "best 0" in result.output


def test_rows_whose_fingertips_would_overlap_get_a_status(run, tmp_path):
    """Fingertips of 30 cm on the 2 m box: some rows put two of them closer than 60 cm apart."""
    from graspscan.sim.trial import fingertips_overlap

    out = tmp_path / "big-tips.parquet"
    assert invoke("simulate", run, "--rows", "all", "--finger-radius", 0.3, "-o", out, "--workers", 1, "-q").exit_code == 0
    table, _ = simulated(out)
    contacts = pq.read_table(run.parent / "box.contacts.parquet").to_pydict()
    points = np.column_stack([contacts[a] for a in "xyz"])
    normals = np.column_stack([contacts[a] for a in ("nx", "ny", "nz")])
    ids = np.column_stack([table.column(a).to_numpy() for a in "ijkl"]).astype(int)
    expected = [fingertips_overlap(points[row], normals[row], 0.3) for row in ids]
    statuses = table.column("sim_status").to_pylist()
    assert any(expected) and [s == "fingertips overlap" for s in statuses] == expected


@pytest.mark.filterwarnings("always::graspscan.errors.SimulationWarning")  # shown by the CLI, as outside the tests
def test_fingertips_larger_than_the_runs_are_warned_of(tmp_path):
    path = tmp_path / "reach.parquet"
    assert invoke("enumerate", BOX, "-n", 10, "--finger-radius", 0.01, "-o", path, "--workers", 1, "-q").exit_code == 0
    quiet = invoke("simulate", path, "--top", 1, "-o", tmp_path / "same.parquet", "--workers", 1)  # the run's 10 mm
    assert quiet.exit_code == 0 and "warning" not in quiet.output
    _, metadata = simulated(tmp_path / "same.parquet")
    assert metadata["simulate"]["settings"]["finger_radius"] == pytest.approx(0.01)
    result = invoke("simulate", path, "--top", 1, "--finger-radius", 0.02, "-o", tmp_path / "big.parquet", "--workers", 1)
    assert result.exit_code == 0
    assert "warning: the run kept contacts a fingertip of radius 10 mm reaches; the simulation's fingertips are 20 mm" in result.output


def test_a_scaled_run_simulates_its_scaled_mesh(tmp_path):
    """Regression: a run of ``enumerate --scale 0.1`` has its contacts on the box of 20 cm; the mesh it records is
    the 2 m file, and simulated unscaled every contact was off the collision shape."""
    path = tmp_path / "small.parquet"
    assert invoke("enumerate", BOX, "-n", 10, "--scale", 0.1, "--certificates", "-o", path, "--workers", 1, "-q").exit_code == 0
    out = tmp_path / "small.sim.parquet"
    assert invoke("simulate", path, "--rows", "all", "-o", out, "--workers", 1, "-q").exit_code == 0
    table, metadata = simulated(out)
    assert metadata["simulate"]["object"]["size_m"] == pytest.approx(0.1 * np.sqrt(4 + 1.96 + 1))
    assert "contact off the collision shape" not in set(table.column("sim_status").to_pylist())


@pytest.mark.filterwarnings("always::graspscan.errors.MeshWarning")  # shown by the CLI, as outside the tests
def test_a_mesh_other_than_the_runs_is_refused_unless_allowed(run, tmp_path):
    other = tmp_path / "other.stl"
    other.write_bytes((MESHES / "triangular_prism.stl").read_bytes())
    out = tmp_path / "o.parquet"
    one_error_line(invoke("simulate", run, "--top", 1, "--mesh", other, "-o", out, "--workers", 1), "--allow-changed-mesh")
    assert not out.exists()
    result = invoke("simulate", run, "--top", 1, "--mesh", other, "--allow-changed-mesh", "-o", out, "--workers", 1, "-q")
    assert result.exit_code == 0 and "not the mesh the run used" in result.output
    _, metadata = simulated(out)
    from graspscan.surface.mesh import mesh_sha256

    assert metadata["simulate"]["mesh_sha256"] == mesh_sha256(other)
