"""What a compiled hand model is made of: fingers, joints, limits, tendons, actuators and collision pairs.

``hand_structure`` reads a compiled model (``model.build_hand_model``) once:

- the joints of the hand (every joint below the root but its free joint):
  hinges and slides, each with its limits; ball joints and other free bodies
  are refused;
- the limited fixed tendons, ``ten_length = sum_j coef_j q_j`` within
  ``tendon_range``: a tendon over one joint is a bound on that joint (folded
  into its limits, the same constraint), one over several joints a coupling
  row that every step keeps inside its range; a limited spatial tendon is
  refused (its length is not linear in the joints);
- the rest pose: the model's reference pose with the hand file's ``[rest]``
  over it, which must lie inside every joint and tendon limit;
- the collision geoms of the hand (the hand file's ``collision_group``, or
  every geom with ``contype`` or ``conaffinity`` set) and the pairs of them
  that may not overlap: all but the adjacent ones, two geoms being adjacent
  when they are on one body or when one's body is the other's nearest
  ancestor that carries collision geoms (a knuckle body without geoms of its
  own does not separate a finger's first link from the palm). The model's
  collision flags play no part: ``mj_geomDistance`` measures any pair.
- the actuators' transmissions and force ranges (``grip``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import tol_hand
from ..errors import HandError, printable
from .handfile import HandFile

__all__ = ["HandStructure", "hand_structure"]


@dataclass(frozen=True, eq=False)
class HandStructure:
    """A compiled hand model's structure (module docstring); indices into the model's arrays.

    Parameters
    ----------
    root_body, free_qpos, free_dof : int
        The root body, the address of its free joint's 7 qpos and 6 dofs.
    finger_bodies : (4,) int
    centres, pads : (4, 3) float64
        Fingertip centres and pad directions in their bodies' frames.
    radii : (4,) float64
    joint_names : tuple of str
        The hand's joints (hinge or slide), in model order: the ``qpos`` column's order.
    joint_qpos, joint_dofs : (J,) int
    lower, upper : (nv,) float64
        Each dof's limits (tendons over one joint folded in); +-inf for the
        free root's dofs and unlimited joints.
    coupling_rows : (C, nv) float64
        Limited fixed tendons over several joints: ``rows @ qpos`` (by dof).
    coupling_lower, coupling_upper : (C,) float64
    tendon_ids : (C,) int
    rest_qpos : (nq,) float64
        The rest pose, the root at the origin unrotated.
    finger_dofs : tuple of 4 (k,) int arrays
        The dofs that move each fingertip body, the root's among them.
    active_dofs : (a,) int
        Their union, ascending: the dofs the inverse kinematics moves.
    hand_geoms : (G,) int
        The hand's collision geoms.
    hand_pairs : (P, 2) int
        The pairs of them that may not overlap (not adjacent).
    finger_geoms : tuple of 4 (k,) int arrays
        The collision geoms on each fingertip body.
    actuator_rows : (U, nv) float64
        Each actuator's generalised force per unit of its force.
    actuator_lower, actuator_upper : (U,) float64
        Its force range (+-inf when unlimited).
    """

    root_body: int
    free_qpos: int
    free_dof: int
    finger_bodies: np.ndarray
    centres: np.ndarray
    pads: np.ndarray
    radii: np.ndarray
    joint_names: tuple
    joint_qpos: np.ndarray
    joint_dofs: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    coupling_rows: np.ndarray
    coupling_lower: np.ndarray
    coupling_upper: np.ndarray
    tendon_ids: np.ndarray
    rest_qpos: np.ndarray
    finger_dofs: tuple
    active_dofs: np.ndarray
    hand_geoms: np.ndarray
    hand_pairs: np.ndarray
    finger_geoms: tuple
    actuator_rows: np.ndarray
    actuator_lower: np.ndarray
    actuator_upper: np.ndarray


def _fail(hand: HandFile, message: str):
    raise HandError(f"hand file {printable(str(hand.path))}: {message}")


def _name(mujoco, model, kind, index: int) -> str:
    return mujoco.mj_id2name(model, kind, index) or f"#{index}"


def _subtree(model, root: int) -> set[int]:
    """The bodies at or below ``root``."""
    inside = {root}
    for body in range(root + 1, model.nbody):  # MuJoCo numbers a parent before its children
        if int(model.body_parentid[body]) in inside:
            inside.add(body)
    return inside


def _chain_dofs(model, body: int) -> np.ndarray:
    """The dofs of the joints on the path from the world to ``body``."""
    dofs = []
    while body > 0:
        start, count = int(model.body_dofadr[body]), int(model.body_dofnum[body])
        dofs.extend(range(start, start + count))
        body = int(model.body_parentid[body])
    return np.array(sorted(dofs), dtype=np.int64)


def _joints(mujoco, model, hand: HandFile, bodies: set[int], root: int):
    kinds = mujoco.mjtJoint
    names, qpos, dofs, free = [], [], [], None
    for joint in range(model.njnt):
        body, kind = int(model.jnt_bodyid[joint]), int(model.jnt_type[joint])
        name = _name(mujoco, model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        if body not in bodies:
            _fail(hand, f"joint {name!r} is not part of the hand below {hand.root!r}: remove its body in [model.remove]")
        if body == root and kind == int(kinds.mjJNT_FREE):
            free = joint
        elif kind in (int(kinds.mjJNT_HINGE), int(kinds.mjJNT_SLIDE)):
            names.append(name)
            qpos.append(int(model.jnt_qposadr[joint]))
            dofs.append(int(model.jnt_dofadr[joint]))
        else:
            _fail(hand, f"joint {name!r} is a {'ball' if kind == int(kinds.mjJNT_BALL) else 'free'} joint: graspscan hand moves hinges and slides")
    return free, tuple(names), np.array(qpos, dtype=np.int64), np.array(dofs, dtype=np.int64)


def _limits(model, joint_dofs, joint_qpos) -> tuple[np.ndarray, np.ndarray]:
    lower, upper = np.full(model.nv, -np.inf), np.full(model.nv, np.inf)
    for dof in joint_dofs:
        joint = int(model.dof_jntid[dof])
        if model.jnt_limited[joint]:
            lower[dof], upper[dof] = model.jnt_range[joint]
    return lower, upper


def _tendons(mujoco, model, hand: HandFile, lower, upper):
    """Fold one-joint tendons into ``lower``/``upper`` (in place); the coupling rows of the others."""
    rows, low, high, ids = [], [], [], []
    for tendon in range(model.ntendon):
        if not model.tendon_limited[tendon]:
            continue
        start, count = int(model.tendon_adr[tendon]), int(model.tendon_num[tendon])
        name = _name(mujoco, model, mujoco.mjtObj.mjOBJ_TENDON, tendon)
        row = np.zeros(model.nv)
        for wrap in range(start, start + count):
            if int(model.wrap_type[wrap]) != int(mujoco.mjtWrap.mjWRAP_JOINT):
                _fail(hand, f"tendon {name!r} is a limited spatial tendon: graspscan hand enforces fixed tendons only")
            row[int(model.jnt_dofadr[int(model.wrap_objid[wrap])])] += float(model.wrap_prm[wrap])
        a, b = (float(x) for x in model.tendon_range[tendon])
        used = np.flatnonzero(row)
        if len(used) == 1:  # coef q in [a, b]: a bound on q, the same constraint
            dof, coef = int(used[0]), float(row[used[0]])
            bound = sorted((a / coef, b / coef))
            lower[dof], upper[dof] = max(lower[dof], bound[0]), min(upper[dof], bound[1])
        elif len(used) > 1:
            rows.append(row), low.append(a), high.append(b), ids.append(tendon)
        elif not a <= 0.0 <= b:
            _fail(hand, f"tendon {name!r} has zero length, outside its range [{a:g}, {b:g}]")
    nv = model.nv
    return (np.array(rows).reshape(-1, nv), np.array(low), np.array(high), np.array(ids, dtype=np.int64))


def _rest(mujoco, model, hand: HandFile, names, joint_qpos, free_qpos, lower, upper, rows, low, high, joint_dofs):
    qpos = np.array(model.qpos0, dtype=np.float64)
    qpos[free_qpos:free_qpos + 7] = (0, 0, 0, 1, 0, 0, 0)
    where = dict(zip(names, joint_qpos))
    for joint, value in hand.rest.items():
        if joint not in where:
            _fail(hand, f"rest names the joint {joint!r}, which is not a hinge or slide joint of the hand")
        qpos[where[joint]] = value
    by_dof = np.zeros(model.nv)
    by_dof[joint_dofs] = qpos[joint_qpos]
    for name, dof, value in zip(names, joint_dofs, by_dof[joint_dofs]):
        if not lower[dof] - tol_hand.limit <= value <= upper[dof] + tol_hand.limit:
            _fail(hand, f"the rest pose puts joint {name!r} at {value:g}, outside its limits [{lower[dof]:g}, {upper[dof]:g}] (give it in [rest])")
    lengths = rows @ by_dof
    for tendon, length, a, b in zip(range(len(rows)), lengths, low, high):
        if not a - tol_hand.limit <= length <= b + tol_hand.limit:
            _fail(hand, f"the rest pose puts a coupling tendon at length {length:g}, outside its range [{a:g}, {b:g}] (give the joints in [rest])")
    return qpos


def _collision_geoms(model, hand: HandFile, bodies: set[int]) -> np.ndarray:
    geoms = []
    for geom in range(model.ngeom):
        if int(model.geom_bodyid[geom]) not in bodies:
            continue
        if hand.collision_groups is not None:
            chosen = int(model.geom_group[geom]) in hand.collision_groups
        else:
            chosen = bool(model.geom_contype[geom]) or bool(model.geom_conaffinity[geom])
        if chosen:
            geoms.append(geom)
    if not geoms:
        how = f"in collision_group {list(hand.collision_groups)}" if hand.collision_groups is not None else "with contype or conaffinity set"
        _fail(hand, f"the hand has no collision geoms {how}: penetration cannot be measured")
    return np.array(geoms, dtype=np.int64)


def _non_adjacent_pairs(model, geoms: np.ndarray) -> np.ndarray:
    """Pairs of ``geoms`` that are not adjacent (module docstring)."""
    carrying = {int(model.geom_bodyid[g]) for g in geoms}

    def link_parent(body: int) -> int:
        body = int(model.body_parentid[body])
        while body > 0 and body not in carrying:
            body = int(model.body_parentid[body])
        return body

    parent = {body: link_parent(body) for body in carrying}
    pairs = []
    for a in range(len(geoms)):
        for b in range(a + 1, len(geoms)):
            first, second = int(model.geom_bodyid[geoms[a]]), int(model.geom_bodyid[geoms[b]])
            if first != second and parent[first] != second and parent[second] != first:
                pairs.append((int(geoms[a]), int(geoms[b])))
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


def _actuators(mujoco, model, tendon_rows: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each actuator's generalised force per unit force, and its force range (joint and fixed-tendon transmissions)."""
    rows = np.zeros((model.nu, model.nv))
    lower, upper = np.full(model.nu, -np.inf), np.full(model.nu, np.inf)
    kinds = mujoco.mjtTrn
    for actuator in range(model.nu):
        gear, target = float(model.actuator_gear[actuator, 0]), int(model.actuator_trnid[actuator, 0])
        if int(model.actuator_trntype[actuator]) == int(kinds.mjTRN_JOINT):
            rows[actuator, int(model.jnt_dofadr[target])] = gear
        elif int(model.actuator_trntype[actuator]) == int(kinds.mjTRN_TENDON) and target in tendon_rows:
            rows[actuator] = gear * tendon_rows[target]
        if model.actuator_forcelimited[actuator]:
            lower[actuator], upper[actuator] = model.actuator_forcerange[actuator]
        elif (model.actuator_ctrllimited[actuator] and int(model.actuator_biastype[actuator]) == int(mujoco.mjtBias.mjBIAS_NONE)
              and int(model.actuator_gaintype[actuator]) == int(mujoco.mjtGain.mjGAIN_FIXED)):
            gain = float(model.actuator_gainprm[actuator, 0])  # a motor: force = gain ctrl
            lower[actuator], upper[actuator] = sorted(gain * model.actuator_ctrlrange[actuator])
    return rows, lower, upper


def _fixed_tendon_rows(mujoco, model) -> dict:
    rows = {}
    for tendon in range(model.ntendon):
        start, count = int(model.tendon_adr[tendon]), int(model.tendon_num[tendon])
        if all(int(model.wrap_type[w]) == int(mujoco.mjtWrap.mjWRAP_JOINT) for w in range(start, start + count)):
            row = np.zeros(model.nv)
            for wrap in range(start, start + count):
                row[int(model.jnt_dofadr[int(model.wrap_objid[wrap])])] += float(model.wrap_prm[wrap])
            rows[tendon] = row
    return rows


def hand_structure(mujoco, model, hand: HandFile, excluded_bodies: set[int]) -> HandStructure:
    """Read the structure of a compiled hand model (module docstring).

    ``excluded_bodies`` are bodies graspscan added (the probes): not the hand's.

    Raises
    ------
    HandError
        As ``model.build_hand_model``.
    """
    body_kind = mujoco.mjtObj.mjOBJ_BODY
    root = mujoco.mj_name2id(model, body_kind, hand.root)
    bodies = _subtree(model, root)
    finger_bodies = []
    for finger in hand.fingers:
        body = mujoco.mj_name2id(model, body_kind, finger.body)
        if body < 0:
            _fail(hand, f"finger {finger.name!r}: body {finger.body!r} is not a body of the model")
        if body not in bodies:
            _fail(hand, f"finger {finger.name!r}: body {finger.body!r} is not below the root {hand.root!r}")
        finger_bodies.append(body)
    moving = {b for b in range(1, model.nbody) if b not in excluded_bodies and model.body_dofnum[b] > 0}
    for body in sorted(moving - bodies):
        _fail(hand, f"body {_name(mujoco, model, body_kind, body)!r} moves but is not part of the hand: remove it in [model.remove]")
    free, names, joint_qpos, joint_dofs = _joints(mujoco, model, hand, bodies | excluded_bodies, root)
    lower, upper = _limits(model, joint_dofs, joint_qpos)
    rows, low, high, ids = _tendons(mujoco, model, hand, lower, upper)
    free_qpos = int(model.jnt_qposadr[free])
    rest = _rest(mujoco, model, hand, names, joint_qpos, free_qpos, lower, upper, rows, low, high, joint_dofs)
    finger_dofs = tuple(_chain_dofs(model, body) for body in finger_bodies)
    geoms = _collision_geoms(model, hand, bodies)
    finger_geoms = tuple(geoms[np.asarray(model.geom_bodyid[geoms]) == body] for body in finger_bodies)
    actuator_rows, actuator_lower, actuator_upper = _actuators(mujoco, model, _fixed_tendon_rows(mujoco, model))
    return HandStructure(
        root_body=root,
        free_qpos=free_qpos,
        free_dof=int(model.jnt_dofadr[free]),
        finger_bodies=np.array(finger_bodies, dtype=np.int64),
        centres=np.array([f.centre for f in hand.fingers]),
        pads=np.array([f.pad for f in hand.fingers]),
        radii=np.array([f.radius for f in hand.fingers]),
        joint_names=names,
        joint_qpos=joint_qpos,
        joint_dofs=joint_dofs,
        lower=lower,
        upper=upper,
        coupling_rows=rows,
        coupling_lower=low,
        coupling_upper=high,
        tendon_ids=ids,
        rest_qpos=rest,
        finger_dofs=finger_dofs,
        active_dofs=np.unique(np.concatenate(finger_dofs)),
        hand_geoms=geoms,
        hand_pairs=_non_adjacent_pairs(model, geoms),
        finger_geoms=finger_geoms,
        actuator_rows=actuator_rows,
        actuator_lower=actuator_lower,
        actuator_upper=actuator_upper,
    )
