"""The command line starts fast: importing it, --version and --help load no numerics."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.common import BOX, ROOT, runner

HEAVY = ("trimesh", "clarabel", "scipy", "numba")  # each costs a tenth of a second or more to import

PROBE = """
import json, sys
import graspscan.cli
loaded = {"import": sorted(m for m in HEAVY if m in sys.modules)}
for argument in ARGUMENTS:
    try:
        graspscan.cli.app([argument], prog_name="graspscan")
    except SystemExit:
        pass
loaded["run"] = sorted(m for m in HEAVY if m in sys.modules)
print(json.dumps(loaded))
"""


@pytest.mark.parametrize("argument", ["--version", "--help"])
@pytest.mark.subprocess
def test_cli_import_and_its_version_and_help_load_no_trimesh_clarabel_or_scipy(argument):
    """Regression: every command took 1.2 to 1.4 s to start, trimesh and the solver imported eagerly."""
    code = f"HEAVY = {HEAVY!r}\nARGUMENTS = [{argument!r}]\n" + PROBE
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    loaded = json.loads(done.stdout.strip().splitlines()[-1])
    assert loaded == {"import": [], "run": []}


@pytest.mark.subprocess
def test_the_public_api_still_imports_on_first_use():
    code = (
        "import sys, graspscan\n"
        "assert 'pyarrow' not in sys.modules\n"
        "assert set(graspscan._EXPORTS) == set(graspscan.__all__) - {'__version__'}\n"
        "from graspscan import Contacts, read_contacts\n"
        "assert graspscan.contacts.Contacts is Contacts and 'Contacts' in dir(graspscan)\n"
        "print('pyarrow' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=False)
    assert done.returncode == 0 and done.stdout.strip() == "True", done.stderr


@pytest.mark.filterwarnings("always::graspscan.surface.mesh.MeshWarning")  # shown by the CLI, as outside the tests
@pytest.mark.subprocess
def test_output_to_a_pipe_is_neither_wrapped_nor_truncated(tmp_path, monkeypatch):
    """Regression: logs broke mid-number at 80 columns and the bench table read "Unf…"."""
    import trimesh

    from graspscan.cli import application as cli

    monkeypatch.delenv("COLUMNS", raising=False)
    monkeypatch.setattr(cli, "out", cli._LazyConsole())
    monkeypatch.setattr(cli, "err", cli._LazyConsole(stderr=True))
    sheet = tmp_path / "a_rather_long_name_for_an_open_sheet_so_that_the_warning_is_long.stl"
    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    # one triangle less: an open surface, which loads with a long one-line warning
    trimesh.Trimesh(box.vertices, box.faces[:-1], process=False).export(sheet)
    done = runner.invoke(cli.app, ["bench", str(sheet), "-n", "7", "--grasps", "20", "--workers", "1"])
    assert done.exit_code == 0, done.output
    assert "Unfiltered (s)" in done.stdout and "Exact us/query" in done.stdout and "…" not in done.stdout
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    warning = [line for line in lines if not line.startswith("grasps ")]  # the rest: plain progress lines
    assert len(warning) == 1 and warning[0].startswith("warning: mesh") and warning[0].endswith("where the surface is open")
    done = runner.invoke(cli.app, ["enumerate", str(BOX), "-n", "24", "-o", str(tmp_path / "b.parquet"), "--workers", "1"])
    assert done.exit_code == 0, done.output
    lines = done.stdout.splitlines()
    assert len(lines) == 2 and lines[0].startswith("10,626 grasps: ") and "grasps/s)" in lines[0] and lines[1].startswith("wrote ")


RUN_PROBE = """
import json, sys
import graspscan.cli
try:
    graspscan.cli.app(ARGUMENTS, prog_name="graspscan")
except SystemExit as done:
    assert done.code in (0, None), done.code
print(json.dumps(sorted(m for m in UNNEEDED if m in sys.modules)))
"""


@pytest.mark.subprocess
def test_a_run_from_a_contacts_file_and_check_load_no_mesh_solver_cluster_or_plotting_code(tmp_path):
    """Regression: every run imported trimesh and scipy (0.6 s) even from a contacts file; Clarabel came with the exact stage."""
    unneeded = ("trimesh", "scipy", "clarabel", "dask", "distributed", "matplotlib", "numba")
    box = tmp_path / "box.parquet"
    assert runner.invoke(__import__("graspscan.cli", fromlist=["app"]).app,
                         ["enumerate", str(BOX), "-n", "10", "-o", str(box), "--quiet", "--workers", "1"]).exit_code == 0
    contacts = tmp_path / "box.contacts.parquet"
    for arguments in (["enumerate", "--contacts", str(contacts), "-o", str(tmp_path / "again.parquet"), "--quiet"],
                      ["check", str(box), "0", "1", "2", "3"], ["info", str(box)]):
        code = f"UNNEEDED = {unneeded!r}\nARGUMENTS = {arguments!r}\n" + RUN_PROBE
        done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=False)
        assert done.returncode == 0, done.stderr
        assert json.loads(done.stdout.strip().splitlines()[-1]) == [], arguments
