"""The small hand the default suite uses, written by the tests themselves, and independent re-checks.

``write_test_hand(folder)`` writes ``test_hand.xml`` (MJCF) and ``test_hand.toml`` (its hand file):
a box palm (8 x 2 x 9 cm) and four fingers of three hinge joints each, in metres: three fingers on
top of the palm (links of 4.5, 3 and 2.2 cm, capsules of radius 9 mm, curling towards -y) and a
thumb on the palm's front face (curling up, towards +z). The middle finger's two last joints are
coupled by a limited fixed tendon (q2 - q3 within +-0.15) and only its second is driven; every
other joint has a motor of force range +-1. A floor plane and a target site are in the model for
the hand file to remove. ``recheck`` measures a pose from scratch with raw MuJoCo calls, sharing
no code with ``graspscan.hand``'s checks.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

FINGER_X = (0.025, 0.0, -0.025)
RADIUS = 0.009
LINKS = (0.045, 0.03, 0.022)


def _finger(name: str, pos: str, quat: str, axis: str) -> str:
    first, second, tip = LINKS
    return f"""
    <body name="{name}_proximal" pos="{pos}" quat="{quat}">
      <joint name="{name}_j1" type="hinge" axis="{axis}" range="-0.2 1.6"/>
      <geom type="capsule" fromto="0 0 0 0 0 {first}" size="{RADIUS}"/>
      <body name="{name}_middle" pos="0 0 {first}">
        <joint name="{name}_j2" type="hinge" axis="{axis}" range="0 1.6"/>
        <geom type="capsule" fromto="0 0 0 0 0 {second}" size="{RADIUS}"/>
        <body name="{name}_distal" pos="0 0 {second}">
          <joint name="{name}_j3" type="hinge" axis="{axis}" range="0 1.4"/>
          <geom type="capsule" fromto="0 0 0 0 0 {tip}" size="{RADIUS}"/>
        </body>
      </body>
    </body>"""


def test_hand_xml(scale: float = 1.0) -> str:
    """The test hand's MJCF; ``scale`` multiplies every length (1000: the same hand in millimetres)."""
    fingers = "".join(_finger(f"f{k}", f"{x} 0 0.09", "1 0 0 0", "1 0 0") for k, x in enumerate(FINGER_X))
    fingers += _finger("thumb", "0.02 -0.01 0.02", "0.70710678 0.70710678 0 0", "-1 0 0")
    motors = "".join(
        f'<motor joint="{name}" gear="1" ctrlrange="-1 1" ctrllimited="true"/>'
        for name in [f"f{k}_j{j}" for k in range(3) for j in (1, 2, 3)] + [f"thumb_j{j}" for j in (1, 2, 3)]
        if name != "f1_j3"
    )
    xml = f"""<mujoco model="graspscan test hand">
  <compiler angle="radian"/>
  <worldbody>
    <geom name="floor" type="plane" pos="0 0 -0.5" size="1 1 0.1"/>
    <site name="target" pos="0 -0.05 0.1" size="0.005"/>
    <body name="palm" pos="0 0 0">
      <geom name="palm" type="box" pos="0 0 0.045" size="0.04 0.01 0.045"/>{fingers}
    </body>
  </worldbody>
  <tendon>
    <fixed name="f1_coupling" limited="true" range="-0.15 0.15">
      <joint joint="f1_j2" coef="1"/>
      <joint joint="f1_j3" coef="-1"/>
    </fixed>
  </tendon>
  <actuator>{motors}</actuator>
</mujoco>
"""
    if scale == 1.0:
        return xml
    import re

    def scaled(match):
        values = [float(v) * scale for v in match.group(2).split()]
        return f'{match.group(1)}="{" ".join(f"{v:g}" for v in values)}"'

    return re.sub(r'\b(pos|size|fromto)="([^"]*)"', scaled, xml)


def _finger_table(name: str, body: str, pad: str, thumb: bool = False) -> str:
    """One [[fingers]] table of the test hand: the sphere at its distal capsule's cap."""
    return (f'\n[[fingers]]\nname = "{name}"\nbody = "{body}"\ncentre = [0, 0, {LINKS[2]}]\nradius = {RADIUS}\n'
            f"pad = {pad}\n" + ("thumb = true\n" if thumb else ""))


FINGER_TABLES = "".join(
    [_finger_table(name, f"f{k}_distal", "[0, -1, 0]") for k, name in enumerate(("index", "middle", "ring"))]
    + [_finger_table("thumb", "thumb_distal", "[0, 1, 0]", thumb=True)]
)

REST = """
[rest]
f0_j1 = 0.3
f0_j2 = 0.3
f0_j3 = 0.3
f1_j1 = 0.3
f1_j2 = 0.3
f1_j3 = 0.3
f2_j1 = 0.3
f2_j2 = 0.3
f2_j3 = 0.3
thumb_j1 = 0.3
thumb_j2 = 0.3
thumb_j3 = 0.3
"""


def test_hand_toml(model: str = "test_hand.xml", unit: str = "m", fingers: str = FINGER_TABLES, root: str = "palm") -> str:
    return f"""# the graspscan test hand
[model]
file = "{model}"
unit = "{unit}"
root = "{root}"

[model.remove]
geoms = ["floor"]
sites = ["target"]
{REST}{fingers}"""


def write_test_hand(folder: Path, *, xml_scale: float = 1.0, **toml) -> Path:
    """Write the test hand's MJCF and hand file into ``folder``; the hand file's path."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "test_hand.xml").write_text(test_hand_xml(xml_scale))
    path = folder / "test_hand.toml"
    path.write_text(test_hand_toml(**toml))
    return path


def random_pose(hand_model, rng: np.random.Generator, mujoco) -> np.ndarray:
    """A qpos with every used joint uniform inside its limits and the coupling tendons' ranges (by rejection)."""
    s = hand_model.structure
    while True:
        qpos = np.array(s.rest_qpos)
        for dof, adr in zip(s.joint_dofs, s.joint_qpos):
            if dof in s.active_dofs:
                qpos[adr] = rng.uniform(s.lower[dof], s.upper[dof])
        by_dof = np.zeros(hand_model.model.nv)
        by_dof[s.joint_dofs] = qpos[s.joint_qpos]
        lengths = s.coupling_rows @ by_dof
        if np.all(lengths >= s.coupling_lower) and np.all(lengths <= s.coupling_upper):
            break
    axis = rng.normal(size=3)
    angle = rng.uniform(0, math.pi)
    quat = np.concatenate(([math.cos(angle / 2)], math.sin(angle / 2) * axis / np.linalg.norm(axis)))
    qpos[s.free_qpos:s.free_qpos + 3] = rng.uniform(-0.1, 0.1, size=3)
    qpos[s.free_qpos + 3:s.free_qpos + 7] = quat
    return qpos


def collision_geoms(model, hand_file, root: int) -> list[int]:
    """The hand's collision geoms, by the hand file's rule: its collision groups, else contype or conaffinity set."""
    inside = {root}
    for body in range(root + 1, model.nbody):
        if model.body_parentid[body] in inside:
            inside.add(body)
    chosen = []
    for geom in range(model.ngeom):
        if int(model.geom_bodyid[geom]) not in inside:
            continue
        if hand_file.collision_groups is not None:
            keep = int(model.geom_group[geom]) in hand_file.collision_groups
        else:
            keep = bool(model.geom_contype[geom] or model.geom_conaffinity[geom])
        if keep:
            chosen.append(geom)
    return chosen


def recheck(mujoco, hand_model, row: dict, points, normals) -> dict:
    """A pose measured from scratch: a fresh MjData, set from the row's root_pos, root_quat and qpos alone.

    Returns the largest centre miss and pad angle, the deepest overlap (hand against object, and
    hand against hand for bodies neither of which is the other's nearest geom-carrying ancestor),
    and whether every joint and tendon limit holds.
    """
    model, hand_file = hand_model.model, hand_model.hand
    scale = hand_model.scale
    data = mujoco.MjData(model)
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, hand_file.root)
    free = next(j for j in range(model.njnt) if model.jnt_bodyid[j] == root)
    adr = model.jnt_qposadr[free]
    data.qpos[adr:adr + 3] = np.asarray(row["root_pos"]) * scale
    data.qpos[adr + 3:adr + 7] = row["root_quat"]
    for name, value in zip(row["joints"], row["qpos"]):
        data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = value
    mujoco.mj_forward(model, data)
    limits = all(
        model.jnt_range[j][0] - 1e-9 <= data.qpos[model.jnt_qposadr[j]] <= model.jnt_range[j][1] + 1e-9
        for j in range(model.njnt) if model.jnt_limited[j] and model.jnt_type[j] in (2, 3)
    ) and all(
        model.tendon_range[t][0] - 1e-9 <= data.ten_length[t] <= model.tendon_range[t][1] + 1e-9
        for t in range(model.ntendon) if model.tendon_limited[t]
    )
    misses, angles = [], []
    for a, f in enumerate(row["finger_of"]):
        finger = hand_file.fingers[f]
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, finger.body)
        rotation = data.xmat[body].reshape(3, 3)
        centre = data.xpos[body] + rotation @ finger.centre
        target = np.asarray(points[a]) * scale - finger.radius * np.asarray(normals[a])
        misses.append(np.linalg.norm(centre - target) / scale)
        cosine = np.clip(rotation @ finger.pad @ np.asarray(normals[a]), -1, 1)
        angles.append(math.degrees(math.acos(cosine)))
    geoms = collision_geoms(model, hand_file, root)
    carrying = {int(model.geom_bodyid[g]) for g in geoms}

    def link_parent(body):
        body = model.body_parentid[body]
        while body > 0 and body not in carrying:
            body = model.body_parentid[body]
        return int(body)

    pairs = [(o, g) for o in hand_model.object_geoms for g in geoms]
    for x, a in enumerate(geoms):
        for b in geoms[x + 1:]:
            ba, bb = int(model.geom_bodyid[a]), int(model.geom_bodyid[b])
            if ba != bb and link_parent(ba) != bb and link_parent(bb) != ba:
                pairs.append((a, b))
    depth = 0.0
    for a, b in pairs:
        depth = max(depth, -mujoco.mj_geomDistance(model, data, int(a), int(b), 0.01, None))
    return {"error": max(misses), "pad_angle": max(angles), "penetration": depth / scale, "limits": limits}
