"""The acceptance test of a hand pose, and the proof that a fingertip would sit inside the object.

A pose reaches a grasp's targets when (``tol_hand``):

- every fingertip centre is within ``centre`` R_f of its target p - R_f n;
- every pad's outward direction is within ``pad_angle_deg`` of its n;
- every joint and coupling tendon is inside its limits;
- no hand collision geom is deeper than ``penetration_m`` in an object piece
  or in a non-adjacent hand geom (``collisions``), the fingertips' own geoms
  and the unused fingers at rest included: a fingertip touches its contact
  at distance 0 and counts like any other geom.

``fingertip_inside`` tests the fingertip spheres alone, at their targets
(the probes of ``model``): one deeper than ``penetration_m`` in the object's
collision shape makes the assignment impossible whatever the hand does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..constants import tol_hand
from .collisions import pair_distances
from .kinematics import fingertips, set_pose

__all__ = ["PoseCheck", "check_pose", "fingertip_inside", "with_overlaps"]


@dataclass(frozen=True)
class PoseCheck:
    """One pose measured against its targets (model units, degrees).

    Parameters
    ----------
    misses : (4,) float64
        |c_f - t_f| by finger.
    pad_angles : (4,) float64
        Degrees between each pad and its n.
    depth : float
        The deepest overlap of a checked pair, >= 0.
    limits_ok : bool
    on_target : bool
        Every test but the overlaps passes: centres, limits, and pads when ``pads``.
    ok : bool
        Every test of the module docstring passes (pads only when ``pads``).
    """

    misses: np.ndarray
    pad_angles: np.ndarray
    depth: float
    limits_ok: bool
    on_target: bool
    ok: bool

    def violation(self, radii: np.ndarray, metres: float) -> float:
        """The worst test's measure over its tolerance (<= 1 for a pose that passes them all)."""
        return max(
            float(np.max(self.misses / (tol_hand.centre * radii))),
            float(np.max(self.pad_angles)) / tol_hand.pad_angle_deg,
            self.depth * metres / tol_hand.penetration_m,
            0.0 if self.limits_ok else math.inf,
        )


def limits_hold(structure, qpos: np.ndarray) -> bool:
    """Whether every hinge and slide joint is inside its limits and every coupling tendon inside its range."""
    by_dof = np.zeros(len(structure.lower))
    by_dof[structure.joint_dofs] = qpos[structure.joint_qpos]
    joints = structure.joint_dofs
    if np.any(by_dof[joints] < structure.lower[joints] - tol_hand.limit) or np.any(by_dof[joints] > structure.upper[joints] + tol_hand.limit):
        return False
    lengths = structure.coupling_rows @ by_dof
    return bool(np.all(lengths >= structure.coupling_lower - tol_hand.limit) and np.all(lengths <= structure.coupling_upper + tol_hand.limit))


def check_pose(mujoco, hand_model, data, qpos, targets, normals, pairs, pads: bool = True, deep_enough=None) -> PoseCheck:
    """Measure ``qpos`` against the targets (module docstring).

    Parameters
    ----------
    targets, normals : (4, 3) float
        By finger, model units.
    pairs : (p, 2) int or None
        The geom pairs to measure (``collisions.checked_pairs``); None: no overlap is measured (depth 0),
        the centres, pads and limits alone (cheaper: for a pose whose other measures already rule it out).
    pads : bool
        Test the pads too (the pre-grasp pose tests positions and overlaps only).
    deep_enough : callable, optional
        ``collisions.pair_distances``': the overlaps stop being measured at the first as deep as it asks (the
        depth is then at least that, not necessarily the deepest).
    """
    model, structure = hand_model.model, hand_model.structure
    set_pose(mujoco, model, data, qpos)
    centres, pad_directions = fingertips(structure, data)
    misses = np.linalg.norm(centres - targets, axis=1)
    angles = np.degrees(np.arccos(np.clip(np.einsum("fi,fi->f", pad_directions, normals), -1.0, 1.0)))
    limits_ok = limits_hold(structure, qpos)
    on_target = bool(
        limits_ok and np.all(misses <= tol_hand.centre * structure.radii)
        and (not pads or np.all(angles <= tol_hand.pad_angle_deg))
    )
    check = PoseCheck(misses, angles, 0.0, limits_ok, on_target, on_target)
    return check if pairs is None else with_overlaps(mujoco, hand_model, data, check, pairs, deep_enough)


def with_overlaps(mujoco, hand_model, data, check: PoseCheck, pairs, deep_enough=None) -> PoseCheck:
    """``check`` of the pose in ``data`` (``check_pose`` measured it without overlaps) with its overlaps measured
    (``check_pose``'s ``pairs`` and ``deep_enough``): the pose is not computed again."""
    tolerance = tol_hand.penetration_m / hand_model.hand.metres
    depth = pair_distances(mujoco, hand_model.model, data, pairs, 2.0 * tolerance, deep_enough).depth
    return replace(check, depth=depth, ok=check.on_target and depth <= tolerance)


def fingertip_inside(mujoco, hand_model, data, points, normals) -> np.ndarray:
    """(4, 4) bool: whether finger f's sphere at contact a's target p_a - R_f n_a sinks into the object.

    Parameters
    ----------
    points, normals : (4, 3) float
        The contacts, model units.

    Returns
    -------
    inside : (4, 4) bool
        ``inside[a, f]``: deeper than ``tol_hand.penetration_m`` in some object piece.
    """
    model, structure = hand_model.model, hand_model.structure
    inside = np.zeros((4, 4), dtype=bool)
    if not len(hand_model.object_geoms):
        return inside
    tolerance = tol_hand.penetration_m / hand_model.hand.metres
    probes = hand_model.probe_bodies
    geoms = np.array([int(model.body_geomadr[b]) for b in probes])
    mocap = np.array([int(model.body_mocapid[b]) for b in probes])
    for shift in range(4):
        contact_of = (np.arange(4) + shift) % 4  # finger f probes contact (f + shift) % 4
        data.mocap_pos[mocap] = points[contact_of] - structure.radii[:, None] * normals[contact_of]
        mujoco.mj_kinematics(model, data)
        pairs = np.array([(g, p) for g in hand_model.object_geoms for p in geoms], dtype=np.int64)
        measured = pair_distances(mujoco, model, data, pairs, 2.0 * tolerance)
        for (_, probe), distance in zip(measured.pairs, measured.distances):
            if -distance > tolerance:
                f = int(np.flatnonzero(geoms == probe)[0])
                inside[contact_of[f], f] = True
    return inside
