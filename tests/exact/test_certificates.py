"""Proved verdicts of the exact stage: ill-conditioned grasps, the certificates, verify, --no-margin."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import graspscan
from tests import grasp_families
from graspscan.run.paper_table import BUNDLED_OBJECTS
from graspscan.constants import tol_exact
from graspscan.contacts import Contacts
from graspscan.exact import certificate, clarabel_socp, decide, stage
from graspscan.exact.grasp_matrix import contact_frames, grasp_matrices, normalized_positions
from graspscan.run.enumeration import enumerate_grasps
from graspscan.record import WorkOptions
from tests.common import MESHES, invoke
from graspscan.codes import Verdict

MU = math.tan(math.radians(10.0))

# two antipodal pinches whose paired contacts are 1e-9 apart (sigma_min/sigma_max 1.2e-9): Clarabel alone says force closure
FALSE_FC = """\
-0.19046537309058184 0.07267815373515307 0.8387220829147094 -0.0 -0.0 -1.0
0.4104882967418481 -0.4946937310665353 1.2853695063532447 0.0 1.0 0.0
0.41048829537695164 -0.49469373085694274 1.285369506126515 -0.0 -1.0 -0.0
-0.19046537289462842 0.07267815419590205 0.8387220842214574 0.0 0.0 1.0
"""
# at 60 degrees Clarabel alone says force closure; contacts 1 and 2 are 4.5e-10 apart
VIOL = """\
0.8435700391807293 -0.7043600603153579 1.3471643512015712 -1.0 0.0 0.0
0.8435700391807293 -1.4087201204073692 1.3471643507003086 -1.0 0.0 0.0
0.8435700391807293 -1.4087201199606758 1.34716435095094 -9.313225754828403e-10 1.0 0.0
0.8435700380617954 -0.7043600600920112 1.3471643507003086 9.313225754828403e-10 0.0 -1.0
"""
# normals within 1e-9 of one plane, at 5 degrees: a filter whose verdict depends on the contact order fails here
ORDER_DEPENDENT = """\
-0.42055834699391587 -0.08245124830609296 -4.5258337598799113e-10 -0.2585648633471705 -0.9659938982427679 1.444405477441211e-09
8.801503009149309e-05 0.06664401296469544 6.139412188664021e-10 0.3519036283764602 -0.936036236657258 -5.409787340946421e-10
-0.0529023207835853 -0.7838316204554173 -2.538679811283243e-10 -0.8357867475187426 0.54905419830108 -7.197819670608796e-11
-0.5623744710246878 0.21563320743715036 -2.235676966727243e-10 0.43108437278098827 -0.9023116221927001 1.1630207671163122e-10
"""
ILL_CONDITIONED_GRASPS = {"false_fc": (FALSE_FC, 10.0), "viol": (VIOL, 60.0), "order_dependent": (ORDER_DEPENDENT, 5.0)}


def grasp_of(text):
    values = np.array([[float(x) for x in line.split()] for line in text.splitlines()])
    return values[:, :3], values[:, 3:]


def all_orders(points, normals):
    orders = [list(o) for o in itertools.permutations(range(4))]
    return np.stack([points[o] for o in orders]), np.stack([normals[o] for o in orders])


@pytest.mark.parametrize("name", list(ILL_CONDITIONED_GRASPS))
def test_ill_conditioned_grasps_are_proved_not_force_closure_in_every_contact_order(name):
    """falsefc, viol (60 deg) and the order-dependent one (5 deg): not force closure, proved, in all 24 orders."""
    text, angle = ILL_CONDITIONED_GRASPS[name]
    points, normals = all_orders(*grasp_of(text))
    result = decide(points, normals, math.tan(math.radians(angle)))
    assert (result.verdict == Verdict.NOT_FORCE_CLOSURE).all()
    assert (result.margin == 0.0).all() and np.isnan(result.forces).all()


@pytest.mark.parametrize("name", list(ILL_CONDITIONED_GRASPS))
def test_ill_conditioned_grasps_give_the_same_rows_with_and_without_the_filter(name, tmp_path):
    """enumerate --contacts on the grasp: 0 rows whether the filter runs or not; check exits 0."""
    text, angle = ILL_CONDITIONED_GRASPS[name]
    contacts = tmp_path / "grasp.txt"
    contacts.write_text(text)
    for flags in ([], ["--no-filter"]):
        out = tmp_path / f"out{len(flags)}.parquet"
        result = invoke("enumerate", "--contacts", contacts, "--friction-angle", angle, "-o", out, "-q", "--workers", 1, *flags)
        assert result.exit_code == 0, result.output
        assert pq.read_table(out).num_rows == 0
    result = invoke("check", contacts, 0, 1, 2, 3, "--friction-angle", angle)
    assert result.exit_code == 0 and "verdict: not force closure" in result.output


def test_clarabel_dual_wrench_sign_gives_a_tight_upper_bound():
    """w = -z[:6] (clarabel_socp's convention) bounds t* within the duality gap; -w does not."""
    rng = np.random.default_rng(1)
    points, normals = grasp_families.sphere(rng, 40)
    positions, frames = normalized_positions(points), contact_frames(normals)
    g = grasp_matrices(positions, normals, frames)
    t, _, wrenches, solved = clarabel_socp.ClarabelSOCP(0.3).solve(g)
    errors = certificate.model_error(positions, frames)
    closure = solved & (t > 1e-3)
    assert closure.sum() > 10
    right = certificate.dual_upper_bounds(g, errors, wrenches, 0.3)
    wrong = certificate.dual_upper_bounds(g, errors, -wrenches, 0.3)
    np.testing.assert_allclose(right[closure], t[closure], atol=1e-6)
    assert np.median(wrong[closure] - t[closure]) > 1e-2


def test_bounds_bracket_the_margin_and_verify_accepts_exactly_the_proved_grasps():
    """On every test family: t_lo <= t_hi, no contradiction, verify_certificates agrees with the verdicts."""
    rng = np.random.default_rng(5)
    for name, family in grasp_families.ALL.items():
        points, normals = family(rng, 40)
        result = decide(points, normals, MU)
        assert (result.t_lo <= result.t_hi + 1e-12).all(), name
        proved = certificate.verify_certificates(points, normals, MU, np.nan_to_num(result.forces))
        np.testing.assert_array_equal(proved, result.verdict == Verdict.FORCE_CLOSURE, err_msg=name)
        assert (result.margin > tol_exact.margin).sum() == (result.verdict == Verdict.FORCE_CLOSURE).sum(), name
        closure = result.verdict == Verdict.FORCE_CLOSURE
        assert ((result.t_hi - result.t_lo)[closure] <= tol_exact.margin_gap * MU).all(), name


def test_a_force_changed_by_more_than_the_bound_is_rejected():
    """Moving one tangential component by 2 mu f_n leaves its contact outside the cone: not a proof."""
    rng = np.random.default_rng(2)
    points, normals = grasp_families.box(rng, 200)
    result = decide(points, normals, MU)
    closure = np.flatnonzero(result.verdict == Verdict.FORCE_CLOSURE)[:20]
    forces = result.forces[closure].copy()
    assert certificate.verify_certificates(points[closure], normals[closure], MU, forces).all()
    forces[:, 1] += 2 * MU * forces[:, 0]
    assert not certificate.verify_certificates(points[closure], normals[closure], MU, forces).any()


def test_rank_threshold_decides_near_coincident_pinches():
    """A pinch pair 1e-3 apart is proved force closure; 1e-9 apart it is proved rank deficient."""
    points, normals = grasp_of(FALSE_FC)
    verdicts = []
    for gap in (1e-3, 1e-9):
        moved = points.copy()
        moved[2] = points[1] + gap * np.array([1.0, 0.0, 0.3])  # pair (1, 2) on its +-y normals
        moved[3] = points[0] + gap * np.array([0.2, 1.0, 0.0])  # pair (0, 3) on its +-z normals
        verdicts.append(int(decide(moved[None], normals[None], MU).verdict[0]))
    assert verdicts == [Verdict.FORCE_CLOSURE, Verdict.NOT_FORCE_CLOSURE]


def test_blocks_bound_memory_and_change_nothing(monkeypatch):
    """decide in blocks of 7 grasps gives the verdicts and margins of one block."""
    points, normals = grasp_families.box(np.random.default_rng(4), 30)
    whole = decide(points, normals, MU)
    monkeypatch.setattr(stage, "EXACT_BLOCK", 7)
    blocks = decide(points, normals, MU)
    np.testing.assert_array_equal(blocks.verdict, whole.verdict)
    np.testing.assert_array_equal(blocks.margin, whole.margin)


def family_contacts(family, rng, grasps=3):
    """A contact set of 4 * grasps contacts from one test family; the first grasp is force closure."""
    points, normals = family(rng, 200 * grasps)
    closure = graspscan.force_closure_margin(points, normals, MU) > tol_exact.margin
    assert closure.any(), "no force-closure grasp in the family's sample"
    first = int(np.argmax(closure))
    chosen = [first] + [k for k in range(len(points)) if k != first][: grasps - 1]
    points, normals = points[chosen], normals[chosen]
    return Contacts(points=points.reshape(-1, 3), normals=normals.reshape(-1, 3), faces=np.full(4 * grasps, -1))


def test_enumerate_with_and_without_the_filter_write_the_same_rows_on_every_family():
    """All C(12, 4) grasps of 12 contacts per family, the ill-conditioned ones too; margins and forces too; --no-margin gives the same rows."""
    rng = np.random.default_rng(11)
    for name, family in {**grasp_families.ALL, **grasp_families.ILL_CONDITIONED}.items():
        contacts = family_contacts(family, rng)
        filtered = enumerate_grasps(contacts, MU, workers=1, work=WorkOptions(certificates=True))
        unfiltered = enumerate_grasps(contacts, MU, workers=1, work=WorkOptions(certificates=True, use_filter=False))
        table, other = filtered.table(), unfiltered.table()
        # The same rows; the exact stage solves blocks of other grasps without the filter, so margins
        # agree to the certified 1e-7 and the forces differ but each proves its row (verify_certificates).
        ids = ["i", "j", "k", "l"]
        assert table.num_rows > 0 and table.select(ids).equals(other.select(ids)), name
        assert np.abs(table["margin"].to_numpy() - other["margin"].to_numpy()).max(initial=0.0) <= 1e-7, name
        for rows in (table, other):
            chosen = np.stack([rows[c].to_numpy().astype(np.int64) for c in ids], axis=1)
            forces = np.asarray(rows["forces"].combine_chunks().flatten()).reshape(-1, 12)
            assert graspscan.verify_certificates(contacts.points[chosen], contacts.normals[chosen], MU, forces).all(), name
        verdicts_only = enumerate_grasps(contacts, MU, workers=1, work=WorkOptions(margin=False)).table()
        assert verdicts_only.column_names == ["i", "j", "k", "l"], name
        assert verdicts_only.equals(table.select(["i", "j", "k", "l"])), name
        assert filtered.counts.undecided == unfiltered.counts.undecided == 0, name


def test_undecided_grasps_are_counted_and_not_written(monkeypatch, tmp_path):
    """A solver that proves nothing: every full-rank grasp is undecided, in the counts and the metadata."""

    def useless(self, grasp_matrix):
        count = grasp_matrix.shape[0]
        return np.zeros(count), np.zeros((count, 12)), np.zeros((count, 6)), np.ones(count, bool)

    monkeypatch.setattr(clarabel_socp.ClarabelSOCP, "solve", useless)
    # the compiled kernel proposes and checks its own proofs: it settles nothing here
    monkeypatch.setattr(stage, "_compiled_block", lambda points, *args: stage.ExactResult.empty(len(points)))
    out = tmp_path / "box.parquet"
    result = invoke("enumerate", MESHES / "box.stl", "-n", 10, "-o", out, "--workers", 1)
    assert result.exit_code == 0, result.output
    counts = json.loads(pq.ParquetFile(out).metadata.metadata[b"graspscan"])["counts"]
    assert counts["exact_checks"] >= counts["undecided"] > 0 and counts["force_closure"] == 0
    assert pq.read_table(out).num_rows == 0 and "undecided" in result.output


def test_verify_passes_on_every_bundled_mesh_and_fails_on_a_tampered_force(tmp_path):
    """enumerate --certificates, then verify: exit 0; one force moved outside its cone: exit 1 naming the row."""
    for name, normals in BUNDLED_OBJECTS:
        out = tmp_path / f"{name}.parquet"
        result = invoke("enumerate", MESHES / f"{name}.stl", "-n", 12, "--normals", normals, "-o", out, "-q",
                        "--workers", 1, "--certificates")
        assert result.exit_code == 0, result.output
        assert pq.read_table(out).schema.field("forces").type == pa.list_(pa.float64(), 12)
        result = invoke("verify", out)
        assert result.exit_code == 0, result.output
        assert "certificates prove force closure" in result.output
    table = pq.read_table(out)
    assert table.num_rows > 1
    forces = np.stack(table.column("forces").to_numpy(zero_copy_only=False))
    forces[1, 4] += 2 * MU * forces[1, 3] + 1e-3  # contact 2's u component: outside its cone, by more than the bound
    column = pa.FixedSizeListArray.from_arrays(pa.array(forces.ravel()), 12)
    tampered = table.set_column(table.column_names.index("forces"), "forces", column)
    metadata = {b"graspscan": pq.ParquetFile(out).metadata.metadata[b"graspscan"]}
    pq.write_table(tampered.replace_schema_metadata(metadata), out)
    result = invoke("verify", out)
    assert result.exit_code == 1
    assert "row 1 " in result.output and "1 of" in result.output


def test_verify_refuses_a_file_without_certificates(tmp_path):
    out = tmp_path / "box.parquet"
    assert invoke("enumerate", MESHES / "box.stl", "-n", 8, "-o", out, "-q", "--workers", 1).exit_code == 0
    result = invoke("verify", out)
    assert result.exit_code == 1 and "no certificates" in result.output


def test_no_margin_file_has_no_margin_column_says_so_and_shows(tmp_path):
    out = tmp_path / "box.parquet"
    result = invoke("enumerate", MESHES / "box.stl", "-n", 10, "-o", out, "-q", "--workers", 1, "--no-margin")
    assert result.exit_code == 0, result.output
    assert pq.read_table(out).column_names == ["i", "j", "k", "l"]
    assert json.loads(pq.ParquetFile(out).metadata.metadata[b"graspscan"])["margin"] is False
    result = invoke("show", out, "-o", tmp_path / "scene.glb")
    assert result.exit_code == 0, result.output
    assert "margin not recorded" in result.output


def test_public_names_stay():
    assert graspscan.force_closure_margin is graspscan.exact.force_closure_margin
    assert graspscan.is_force_closure is graspscan.exact.is_force_closure
    assert callable(graspscan.verify_certificates) and Verdict.UNDECIDED == 2
