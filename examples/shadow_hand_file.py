"""Print the [[fingers]] tables of the Shadow hand file from the model's own distal collision capsules.

    python examples/shadow_hand_file.py

Needs gymnasium-robotics installed (its MJCF is read, never copied). For each finger: the
fingertip sphere is the cap of the distal capsule -- centre = the geom's pos + its half-length
along its axis (the geom's z), radius = the capsule's radius -- and the pad's outward direction is
where flexing the distal joint moves that centre: axis x (centre - anchor), with the sign of the
side of the joint's range that is larger (flexion), normalised. All in the distal body's frame.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import mujoco
import numpy as np

FINGERS = (("thumb", "th"), ("first", "ff"), ("middle", "mf"), ("ring", "rf"))


def main() -> None:
    folder = Path(next(iter(importlib.util.find_spec("gymnasium_robotics").submodule_search_locations)))
    spec = mujoco.MjSpec.from_file(str(folder / "envs/assets/hand/reach.xml"))
    for name, short in FINGERS:
        body = spec.body(f"robot0:{short}distal")
        capsule = spec.geom(f"robot0:C_{short}distal")
        joint = body.joints[0]
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, np.asarray(capsule.quat, dtype=np.float64))
        axis_of_capsule = rotation.reshape(3, 3)[:, 2]
        centre = np.asarray(capsule.pos) + capsule.size[1] * axis_of_capsule
        low, high = joint.range
        flexion = 1.0 if abs(high) >= abs(low) else -1.0
        pad = flexion * np.cross(np.asarray(joint.axis, dtype=np.float64), centre - np.asarray(joint.pos))
        pad /= np.linalg.norm(pad)
        print(f'[[fingers]]\nname = "{name}"\nbody = "robot0:{short}distal"')
        print(f"centre = [{', '.join(f'{x:g}' for x in centre)}]\nradius = {capsule.size[0]:g}")
        print(f"pad = [{', '.join(f'{x:g}' for x in np.round(pad, 12) + 0.0)}]" + ("\nthumb = true" if name == "thumb" else "") + "\n")


if __name__ == "__main__":
    main()
