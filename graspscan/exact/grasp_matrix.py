"""Contact frames, normalised positions and the grasp matrix G of four-finger grasps.

For a grasp with contacts p_i and inward unit normals n_i, forces are written
in each contact's frame (n_i, u_i, v_i): f_i = f_n,i n_i + f_u,i u_i + f_v,i v_i.
With positions centred on the contacts' centroid and scaled to unit size, the
grasp matrix G (6 x 12) maps the twelve force components to the net wrench
(force; torque). Force closure and the margin do not change under that
similarity (it multiplies G on the left by an invertible matrix), so G of the
normalised grasp stands for the grasp.
"""

from __future__ import annotations

import numpy as np


def contact_frames(normals: np.ndarray) -> np.ndarray:
    """Orthonormal contact frames.

    Parameters
    ----------
    normals : (..., 3) float
        Unit inward normals.

    Returns
    -------
    frames : (..., 3, 3) float
        ``frames[..., :, 0]`` is the normal, columns 1 and 2 two unit
        tangents, right-handed.
    """
    # Cross with the coordinate axis least aligned with the normal.
    helper = np.zeros_like(normals)
    axis = np.argmin(np.abs(normals), axis=-1)
    np.put_along_axis(helper, axis[..., None], 1.0, axis=-1)
    u = np.cross(normals, helper)
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    v = np.cross(normals, u)
    return np.stack([normals, u, v], axis=-1)


def normalized_positions(points: np.ndarray) -> np.ndarray:
    """Contacts centred on their centroid and scaled to unit size.

    Parameters
    ----------
    points : (K, 4, 3) float

    Returns
    -------
    (K, 4, 3) float
        The largest distance from the centroid is 1 (0 when all four
        contacts coincide).
    """
    centred = points - points.mean(axis=1, keepdims=True)
    size = np.linalg.norm(centred, axis=-1).max(axis=1)
    size = np.where(size > 0.0, size, 1.0)
    return centred / size[:, None, None]


def grasp_matrices(points: np.ndarray, normals: np.ndarray, frames: np.ndarray | None = None) -> np.ndarray:
    """Grasp matrices with forces in contact frames.

    Parameters
    ----------
    points : (K, 4, 3) float
        Contact positions (normalised by ``normalized_positions``).
    normals : (K, 4, 3) float
        Unit inward normals.
    frames : (K, 4, 3, 3) float, optional
        ``contact_frames(normals)``, if already computed.

    Returns
    -------
    G : (K, 6, 12) float
        Column 3 i + j is the wrench (force; torque p_i x force) of a unit
        force along frame axis j (normal, tangent u, tangent v) of contact i.
    """
    frames = contact_frames(normals) if frames is None else frames  # (K, 4, 3 xyz, 3 axes)
    directions = np.swapaxes(frames, -1, -2)  # (K, 4, 3 axes, 3 xyz)
    torques = np.cross(points[:, :, None, :], directions)  # (K, 4, 3 axes, 3 xyz)
    count = points.shape[0]
    forces = directions.reshape(count, 12, 3)
    return np.concatenate([forces, torques.reshape(count, 12, 3)], axis=-1).transpose(0, 2, 1)
