"""Robust force closure: p_fc of perturbed copies on the bundled box, its Wilson interval, its seeding."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from graspscan.analysis.robust import (
    CloudSurface, MeshSurface, RobustNoise, perturbed_copies, position_noise, robust_columns, wilson_interval,
)
from graspscan.errors import InvalidInputError
from tests.common import BOX

#: Inward normals of the box's +x, -x, +y, -y faces (the box spans +-1, +-0.7, +-0.5).
SIDES = np.array([[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0]], dtype=float)


@pytest.fixture(scope="module")
def box():
    return MeshSurface(trimesh.load(BOX))


def p_fc(surface, points, normals, mu, noise, ids=(0, 1, 2, 3), workers=1):
    return robust_columns(np.array([ids]), np.asarray(points)[None], np.asarray(normals)[None], mu, surface, noise, workers=workers)


def test_a_grasp_deep_in_force_closure_keeps_p_fc_1_under_small_noise(box):
    points = [[1, 0.2, 0.1], [-1, -0.2, -0.1], [0.3, 0.7, -0.2], [-0.3, -0.7, 0.2]]
    columns = p_fc(box, points, SIDES, 0.5, RobustNoise(100, 0.01, 2.0, 0.05, 0))
    assert columns["p_fc"][0] == 1.0
    assert columns["p_fc_lo"][0] < 1.0 == columns["p_fc_hi"][0]
    assert columns["p_fc_undecided"][0] == 0


def test_four_contacts_on_one_face_have_p_fc_0(box):
    points = [[0.5, 0.2, 0.5], [-0.5, 0.3, 0.5], [0.2, -0.4, 0.5], [-0.6, -0.1, 0.5]]
    columns = p_fc(box, points, np.tile([0, 0, -1.0], (4, 1)), 0.5, RobustNoise(100, 0.01, 2.0, 0.05, 0))
    assert columns["p_fc"][0] == 0.0 and columns["p_fc_lo"][0] == 0.0 < columns["p_fc_hi"][0]


def test_contacts_near_an_edge_slide_onto_the_other_face_sometimes(box):
    """0.02 from the +z edge with a 0.1 step: some copies land on the top face, whose normal breaks the grasp."""
    noise = RobustNoise(100, 0.1, 0.0, 0.0, 0)
    near_edge = [[1, 0, 0.48], [-1, 0, 0.48], [0, 0.7, 0], [0, -0.7, 0]]
    middle = [[1, 0, 0], [-1, 0, 0], [0, 0.7, 0], [0, -0.7, 0]]
    assert 0.0 < p_fc(box, near_edge, SIDES, 0.3, noise)["p_fc"][0] < 1.0
    assert p_fc(box, middle, SIDES, 0.3, noise)["p_fc"][0] == 1.0


def test_a_copy_that_slides_over_the_edge_takes_the_other_faces_normal(box):
    noise = RobustNoise(200, 0.1, 0.0, 0.0, 0)
    points = np.array([[[1, 0, 0.48], [-1, 0, 0], [0, 0.7, 0], [0, -0.7, 0]]])
    on, normals, _ = perturbed_copies(np.array([[0, 1, 2, 3]]), points, SIDES[None], 0.3, box, noise)
    first = normals[0, :, 0]
    over = np.isclose(on[0, :, 0, 2], 0.5)
    assert over.any() and (~over).any()
    np.testing.assert_allclose(first[over], np.tile([0, 0, -1.0], (over.sum(), 1)), atol=1e-12)
    assert (np.abs(on[0, :, 0]) <= [1 + 1e-12, 0.7 + 1e-7, 0.5 + 1e-12]).all()  # on the box, never off it


def test_same_seed_same_p_fc_another_seed_other_copies(box):
    points = [[1, 0, 0.48], [-1, 0, 0.48], [0, 0.7, 0], [0, -0.7, 0]]
    first = p_fc(box, points, SIDES, 0.3, RobustNoise(60, 0.1, 3.0, 0.1, 7))["p_fc"]
    again = p_fc(box, points, SIDES, 0.3, RobustNoise(60, 0.1, 3.0, 0.1, 7))["p_fc"]
    copies = [perturbed_copies(np.array([[0, 1, 2, 3]]), np.array([points]), SIDES[None], 0.3, box, RobustNoise(60, 0.1, 3.0, 0.1, seed))[0]
              for seed in (7, 8)]
    assert first == again
    assert not np.array_equal(*copies)


@pytest.mark.subprocess
def test_one_and_two_workers_give_the_same_columns(box):
    rng = np.random.default_rng(3)
    points = np.array([[[1, 0, 0.48], [-1, 0, 0.48], [0, 0.7, 0], [0, -0.7, 0]]] * 6) + rng.uniform(-0.1, 0.1, (6, 4, 3)) * [0, 1, 0.3]
    ids = np.array([[0, 1, 2, 3], [0, 1, 2, 4], [0, 1, 2, 5], [1, 2, 3, 4], [1, 2, 3, 5], [2, 3, 4, 5]])
    noise = RobustNoise(20, 0.1, 3.0, 0.1, 1)
    normals = np.broadcast_to(SIDES, points.shape)
    one = robust_columns(ids, points, normals, 0.3, box, noise, workers=1, block=40)
    two = robust_columns(ids, points, normals, 0.3, box, noise, workers=2, block=40)
    single = robust_columns(ids[4:5], points[4:5], normals[4:5], 0.3, box, noise)  # a grasp's stream is its own
    for name in one:
        np.testing.assert_array_equal(one[name], two[name])
        np.testing.assert_array_equal(one[name][4:5], single[name])


def test_wilson_interval_matches_the_hand_value():
    """8 of 10 at z = 1.96: centre (0.8 + z^2/20) / (1 + z^2/10), half z / (1 + z^2/10) sqrt(0.016 + z^2/400)."""
    low, high = wilson_interval(np.array([8, 0, 10]), 10)
    np.testing.assert_allclose([low[0], high[0]], [0.4901625, 0.9433178], atol=1e-6)
    np.testing.assert_allclose([low[1], high[1]], [0.0, 0.2775328], atol=1e-6)
    assert high[2] == 1.0 and abs(low[2] - 0.7224672) < 1e-6


def test_cloud_copies_lie_on_the_nearest_points_tangent_plane():
    grid = np.stack(np.meshgrid(np.linspace(-1, 1, 21), np.linspace(-1, 1, 21)), -1).reshape(-1, 2)
    cloud = CloudSurface(np.column_stack([grid, np.zeros(len(grid))]), np.tile([0, 0, -1.0], (len(grid), 1)))
    moved = np.array([[[0.31, -0.2, 0.05], [0.0, 0.0, -0.3]]])
    on, normals = cloud.project(np.zeros((1, 3)), moved)
    np.testing.assert_allclose(on, [[[0.31, -0.2, 0.0], [0.0, 0.0, 0.0]]], atol=1e-12)
    np.testing.assert_allclose(normals, np.tile([0, 0, -1.0], (1, 2, 1)))


def test_position_noise_takes_mesh_units_or_a_percentage_of_the_object():
    assert position_noise("0.05", 2.0) == 0.05 and position_noise("1%", 2.0) == 0.02
    for bad in ("-1", "x%", "nan"):
        with pytest.raises(InvalidInputError, match="--position-noise"):
            position_noise(bad, 2.0)
    with pytest.raises(InvalidInputError, match="--robust"):
        RobustNoise(0, 0.1, 1.0, 0.1, 0)


def test_a_huge_friction_spread_gives_copies_the_largest_friction_not_inf(box):
    """exp(F z) passes MAX_MU / mu for the largest spread taken: those copies have all the friction there is, and are
    force closure."""
    from graspscan.constants import MAX_FRICTION_NOISE, MAX_MU

    points = [[1, 0.2, 0.1], [-1, -0.2, -0.1], [0.3, 0.7, -0.2], [-0.3, -0.7, 0.2]]
    noise = RobustNoise(40, 0.0, 0.0, MAX_FRICTION_NOISE, 0)
    _, _, mus = perturbed_copies(np.array([[0, 1, 2, 3]]), np.array([points]), SIDES[None], 0.5, box, noise)
    assert np.isfinite(mus).all() and mus.max() == MAX_MU
    high = int(np.count_nonzero(mus == MAX_MU))
    assert 0 < high < 40 and p_fc(box, points, SIDES, 0.5, noise)["p_fc"][0] >= high / 40  # those at MAX_MU hold


def test_all_s_copies_were_held_at_once_now_memory_is_a_few_blocks_whatever_s(box):
    """quality --robust S took 1.5 GB for one grasp at S = 10^6 (every copy at once): the copies are made and
    decided in blocks of ROBUST_BLOCK_COPIES, so the peak (traced) stays that of a few blocks as S grows."""
    import tracemalloc

    points = np.array([[[1, 0.2, 0.1], [-1, -0.2, -0.1], [0.3, 0.7, -0.2], [-0.3, -0.7, 0.2]]])
    p_fc(box, points[0], SIDES, 0.5, RobustNoise(8, 0.02, 2.0, 0.05, 0))  # kernels loaded before tracing
    tracemalloc.start()
    try:
        columns = p_fc(box, points[0], SIDES, 0.5, RobustNoise(16_384, 0.02, 2.0, 0.05, 0))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert 0.0 < columns["p_fc"][0] <= 1.0
    assert peak < 10e6, f"{peak / 1e6:.1f} MB traced for 16,384 copies (all at once took about 20 MB)"


def test_the_copies_do_not_depend_on_the_block_size(box):
    """A grasp's stream drawn in blocks gives the copies drawn at once: the same p_fc for any block size."""
    points = np.array([[1, 0, 0.48], [-1, 0, 0.48], [0, 0.7, 0], [0, -0.7, 0]])
    ids = np.array([[0, 1, 2, 3], [4, 5, 6, 7]])
    both = np.stack([points, points + [0, 0.1, -0.1]])
    noise = RobustNoise(300, 0.1, 3.0, 0.1, 5)
    whole = robust_columns(ids, both, np.stack([SIDES, SIDES]), 0.3, box, noise)
    blocks = robust_columns(ids, both, np.stack([SIDES, SIDES]), 0.3, box, noise, block=64)
    for name in whole:
        np.testing.assert_array_equal(whole[name], blocks[name])
    assert 0.0 < whole["p_fc"][0] < 1.0  # copies that differ, so equal columns mean equal copies


def test_the_estimate_comes_before_the_copies(box):
    said = []
    points = np.array([[1, 0.2, 0.1], [-1, -0.2, -0.1], [0.3, 0.7, -0.2], [-0.3, -0.7, 0.2]])
    robust_columns(np.array([[0, 1, 2, 3]]), points[None], SIDES[None], 0.5, box, RobustNoise(500, 0.02, 2.0, 0.05, 0),
                   on_estimate=lambda copies, seconds: said.append((copies, seconds)),
                   on_progress=lambda done: said.append(("done", done)))
    assert said[0][0] == 500 and said[0][1] > 0 and said[-1] == ("done", 1)


@pytest.mark.parametrize("option, value, said", [
    ("position", "1e300", "is 0.5 of the object's size .* or more"),
    ("normal", 1e300, "--normal-noise must be at most 180 degrees"),
    ("friction", 1e300, "--friction-noise must be at most 13.8"),
])
def test_a_huge_noise_warned_of_an_overflow_and_ran_now_it_is_refused_as_a_radius_is(box, option, value, said):
    with pytest.raises(InvalidInputError, match=said):
        if option == "position":
            position_noise(value, box.size)
        else:
            RobustNoise(10, 0.01, value if option == "normal" else 5.0, value if option == "friction" else 0.1, 0)


@pytest.mark.parametrize("normals", ["face", "smooth", "cloud"])
def test_a_nanometre_of_noise_keeps_p_fc_1_whatever_the_runs_normal_model(tmp_path, normals):
    """The copies keep the run's normals: a coarse sphere (80 faces) with face or smooth normals, and a cloud.

    Copies judged with face normals on a smooth-normal run lose force closure
    for no noise at all (p_fc far below 1).
    """
    import json

    import pyarrow.parquet as pq

    from tests.common import invoke

    sphere = trimesh.creation.icosphere(subdivisions=1)
    if normals == "cloud":
        source = tmp_path / "sphere.npy"
        points, _ = trimesh.sample.sample_surface_even(sphere, 400, seed=1)
        np.save(source, np.column_stack([points, -points / np.linalg.norm(points, axis=1, keepdims=True)]))  # inward
        mode = ()
    else:
        source = tmp_path / "sphere.stl"
        sphere.export(source)
        mode = ("--normals", normals)
    run, rated = tmp_path / "run.parquet", tmp_path / "rated.parquet"
    assert invoke("enumerate", source, "-n", 12, *mode, "-o", run, "--workers", 1, "--quiet").exit_code == 0
    result = invoke(
        "quality", run, "--robust", 4, "--position-noise", "1e-9", "--normal-noise", 0, "--friction-noise", 0,
        "--workers", 1, "--quiet", "-o", rated,
    )
    assert result.exit_code == 0, result.output
    table = pq.read_table(rated)
    assert table.num_rows > 50 and (table.column("p_fc").to_numpy() == 1.0).all()
    assert json.loads(table.schema.metadata[b"graspscan"])["robust"]["normals"] == normals
