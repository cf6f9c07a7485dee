"""The simulation's settings: the pinned defaults, the DexGraspBench preset, and refusals with one line naming the option."""

from __future__ import annotations

import pytest

from graspscan.errors import InvalidInputError, OptionConflictError
from graspscan.sim.settings import sim_settings


def test_the_defaults_are_the_pinned_settings():
    s = sim_settings()
    assert (s.timestep, s.impratio, s.noslip_iterations, s.cone, s.integrator, s.condim) == (0.002, 10.0, 2, "elliptic", "implicitfast", 3)
    assert s.solref == (0.005, 1.0) and s.solimp == (0.95, 0.99, 0.0005, 0.5, 2.0)
    assert (s.finger_mass, s.stiffness, s.grip, s.mass, s.duration) == (0.02, 800.0, 10.0, 0.1, 1.0)
    resolved = s.resolved(mu=0.3, finger_radius=0.008)
    assert resolved.mu == 0.3 and resolved.force == pytest.approx(1.0)  # 10 m/s^2 times 0.1 kg
    assert resolved.penetration_limit == pytest.approx(0.0005)  # min(0.5 mm, 0.1 x 8 mm)
    assert resolved.finger_contact(0.3).friction == (0.3, 0.0, 0.0) == resolved.object_contact(0.3).friction


def test_dexgraspbench_is_its_repositorys_settings():
    s = sim_settings("dexgraspbench").resolved(mu=0.1, finger_radius=0.008)
    assert (s.timestep, s.condim, s.mu, s.torsional_friction, s.mass, s.duration) == (0.004, 4, 0.6, 0.02, 0.03, 2.0)
    assert s.finger_contact(s.mu).solimp[:3] == (0.5, 0.99, 0.0001) and s.object_contact(s.mu).solref == (0.02, 1.0)
    assert (s.torques, s.axes, s.shift_from, s.max_shift) == (False, "world", "initial", 0.10)
    assert s.force == pytest.approx(0.3)
    with pytest.raises(OptionConflictError, match="--timestep"):
        sim_settings("dexgraspbench", timestep=0.001)


@pytest.mark.parametrize(
    "options, words",
    [
        ({"grip": -1.0}, "--grip"), ({"solref": (0.003, 1.0)}, "--timestep"), ({"cone": "round"}, "--cone"),
        ({"condim": 2}, "--condim"), ({"solimp": (0.99, 0.95, 0.001, 0.5, 2)}, "--solimp"), ({"mu": -0.1}, "--mu"),
    ],
)
def test_a_setting_out_of_range_is_one_line_naming_its_option(options, words):
    with pytest.raises(InvalidInputError, match=words) as error:
        sim_settings(**options)
    assert "\n" not in str(error.value)


def test_a_grip_far_above_the_disturbance_needs_asking_for():
    with pytest.raises(InvalidInputError, match="--allow-strong-grip"):
        sim_settings(grip=60.0).resolved(mu=0.5, finger_radius=0.008)
    assert sim_settings(grip=60.0, allow_strong_grip=True).resolved(mu=0.5, finger_radius=0.008).grip == 60.0
