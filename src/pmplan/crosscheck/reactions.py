"""The engine's reactions of limb 3 (P3, A3, B3) from its joints' Lagrange multipliers.

Limb 3's reactions do not depend on the split of the redundancy at B2, so they
can be compared with pmplan.analysis.reactions; those of B1 and B2 cannot.
"""

from __future__ import annotations

import numpy as np

from pmplan.crosscheck.assembly import EngineModel

__all__ = ["LIMB3_JOINTS", "ROTATION_EQUATIONS", "add_limb3_sensors", "limb3_reactions"]

#: The joints of limb 3, whose reactions do not depend on the split of the redundancy.
LIMB3_JOINTS = ("P3", "A3", "B3")

#: Rotation constraint equations of Exudyn's generic joint, per set of constrained
#: rotation axes: for multiplier k, the pair (axis of joint frame 0, axis of frame 1)
#: whose dot product is held at zero (Exudyn's documentation of ObjectJointGeneric).
ROTATION_EQUATIONS: dict[tuple[int, ...], tuple[tuple[int, int] | None, ...]] = {
    (1, 1, 1): ((2, 1), (2, 0), (0, 1)),  # z0.y1, z0.x1, x0.y1
    (0, 1, 1): (None, (0, 1), (0, 2)),  # revolute about x: x0.y1, x0.z1 (B1, B3)
    (1, 0, 0): ((1, 2), None, None),  # universal: y0.z1
    (0, 0, 0): (None, None, None),
}


def add_limb3_sensors(model: EngineModel) -> None:
    """Sensors for limb3_reactions: the rotations of slider 3, link 3 and the platform
    ("R_<body>"), and each limb-3 joint's ForceLocal ("<joint>F") and TorqueLocal ("<joint>M")."""
    for name in ("slider3", "link3", "platform"):
        model.add_node_sensor(f"R_{name}", name, "RotationMatrix")
    for j in LIMB3_JOINTS:
        model.add_object_sensor(f"{j}F", model.joints[j], "ForceLocal")
        model.add_object_sensor(f"{j}M", model.joints[j], "TorqueLocal")


def _rotations(
    model: EngineModel, body: str | None, local: np.ndarray, t: np.ndarray
) -> np.ndarray:
    """(n, 3, 3) a joint frame's axes in base axes at times t (n,) [s]: the stored body
    rotation times local (local itself, broadcast, for the ground)."""
    if body is None:
        return np.broadcast_to(local, (t.size, 3, 3))
    return model.stored(f"R_{body}", t).reshape(-1, 3, 3) @ local


def limb3_reactions(model: EngineModel, t: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Reactions of P3, A3, B3 at times t (n,) [s]: {joint: (F (n, 3) [N], M (n, 3) [N m])}
    in base axes, exerted by the proximal on the distal body, M about the joint centre.

    Exudyn's generic joint reports its multipliers: ForceLocal (3,) in joint frame 0
    and TorqueLocal (3,), the multipliers of the rotation equations a_k . b_k = 0
    (a_k in frame 0, b_k in frame 1), not a torque vector. With Exudyn's sign
    (M q_dd + C_q^T lambda = f) the force on the distal body is -J0 F_local and the
    moment is -sum_k lambda_k (b_k x a_k), the gradient of a_k . b_k with respect to
    the distal body's rotation. (Checked against Newton-Euler of slider 3 and link 3.)
    Needs add_limb3_sensors before the run.
    """
    out = {}
    for j in LIMB3_JOINTS:
        F = model.stored(f"{j}F", t)
        lam = model.stored(f"{j}M", t)
        fr = model.joint_frames[j]
        J0 = _rotations(model, fr.proximal, fr.frame0, t)
        J1 = _rotations(model, fr.distal, fr.frame1, t)
        force = -np.einsum("kij,kj->ki", J0, F)
        moment = np.zeros((t.size, 3))
        for k, pair in enumerate(ROTATION_EQUATIONS[tuple(fr.axes[3:])]):
            if pair is not None:
                a, b = J0[:, :, pair[0]], J1[:, :, pair[1]]
                moment -= lam[:, k : k + 1] * np.cross(b, a)
        out[j] = (force, moment)
    return out
