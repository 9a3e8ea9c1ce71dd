"""The joints of MODEL.md as Exudyn generic joints: frames and constrained axes (no exudyn).

Joint frames (generic joint, marker 0 on the proximal body, marker 1 on the
distal one; both joint frames coincide at t0 and are given in base axes, then
converted to each body's axes):

- P_i (ground -> slider i): base axes; all constrained but the rail translation.
- U at A_i (slider i -> link i): x = Y x u, y = Y, z = u; rotation about x
  constrained, i.e. t_y0 . t_z1 = 0 with y fixed in the slider (the rail Y) and
  z fixed in the link (its revolute axis u).
- S at A3 (slider 3 -> link 3): translations constrained.
- R at B1 (link 1 -> platform): x = u, y = v, z = w; rotation about x free.
- R at B3 (link 3 -> platform): x = v, y = w, z = u; rotation about x free.
- B2 (link 2 -> platform): x = v, y = w, z = u; translations x, y and rotation
  about x constrained.

The over-constraint (MODEL.md): limbs 1 and 2 both constrain the platform's
translation along u and its rotation about Y x u, so two of the 41 joint
constraints are redundant. They are removed explicitly: the revolute joint at B2
is replaced by a generic joint that frees the translation along u and the
rotations about u and w, keeping the two translations normal to u and one
rotation, about the platform's v (normal to u and never parallel to Y x u in the
workspace). Then 39 joint constraints + 3 drives = 42 = 7 x 6 and Exudyn's
``ComputeSystemDegreeOfFreedom`` finds 3 DOF, none redundant (``model_dof``). The
actuator forces and the reactions of limb 3 do not depend on this split; those of
B1 and B2 do (the compatibility conditions decide them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pmplan.crosscheck.poses import BodyPoses

__all__ = ["B2_KEPT_AXES", "RAIL_AXIS", "JointSpec", "joint_table", "prismatic_axes"]

#: Coordinate index of each slider's rail in base axes: Y, Y, X.
RAIL_AXIS = (1, 1, 0)
#: The splits of the redundancy at B2 (EngineSettings.b2_kept_axis).
B2_KEPT_AXES = ("v", "link", "revolute")


@dataclass(frozen=True)
class JointSpec:
    """One generic joint between two bodies.

    name (A1..B3); proximal, distal: body names (BODY_NAMES); point (3,) [m] the
    joint centre at t0 in base axes; frame (3, 3): the joint frame's axes in base
    axes at t0; axes: Exudyn's constrainedAxes, 1 = constrained, (translations
    x, y, z, rotations about x, y, z) of the joint frame.
    """

    name: str
    proximal: str
    distal: str
    point: np.ndarray
    frame: np.ndarray
    axes: tuple[int, int, int, int, int, int]


def prismatic_axes(i: int) -> tuple[int, int, int, int, int, int]:
    """constrainedAxes of P_i (i = 1, 2, 3): everything but the translation along rail i."""
    axes = [1, 1, 1, 1, 1, 1]
    axes[RAIL_AXIS[i - 1]] = 0
    return (axes[0], axes[1], axes[2], axes[3], axes[4], axes[5])


def joint_table(poses: BodyPoses, b2_kept_axis: str = "v") -> list[JointSpec]:
    """The six body-to-body joints at the pose poses (P_i, to the ground, are apart).

    b2_kept_axis: the one rotation the relaxed joint at B2 keeps, "v" (the
    platform's v) or "link" (link 2's axis); "revolute" gives the plain revolute
    joint with its two redundant constraints. Raises ValueError for another value.
    """
    R = poses.rot["platform"]
    u, v, w = R[:, 0], R[:, 1], R[:, 2]
    Y = np.array([0.0, 1.0, 0.0])
    yu = np.cross(Y, u)
    U_frame = np.column_stack([yu, Y, u])  # x = Y x u, y = Y (slider), z = u (link)
    vwu = np.column_stack([v, w, u])
    pts = poses.points
    if b2_kept_axis == "v":
        B2_frame = vwu
    elif b2_kept_axis == "link":  # keep the rotation about link 2's axis instead
        zb = poses.rot["link2"][:, 2]
        B2_frame = np.column_stack([zb, np.cross(u, zb), u])
    elif b2_kept_axis == "revolute":  # the plain revolute joint: two redundant constraints
        B2_frame = R
    else:
        raise ValueError(
            f"EngineSettings.b2_kept_axis: {b2_kept_axis!r} is not 'v', 'link' or 'revolute'"
        )
    b2_axes = (1, 1, 1, 0, 1, 1) if b2_kept_axis == "revolute" else (1, 1, 0, 1, 0, 0)
    return [
        JointSpec("A1", "slider1", "link1", pts["A1"], U_frame, (1, 1, 1, 1, 0, 0)),
        JointSpec("A2", "slider2", "link2", pts["A2"], U_frame, (1, 1, 1, 1, 0, 0)),
        JointSpec("A3", "slider3", "link3", pts["A3"], np.eye(3), (1, 1, 1, 0, 0, 0)),
        JointSpec("B1", "link1", "platform", pts["B1"], R, (1, 1, 1, 0, 1, 1)),
        # B2: redundancy removed: free along u (z) and about w (y), u (z); keeps rotation about v
        JointSpec("B2", "link2", "platform", pts["B2"], B2_frame, b2_axes),
        JointSpec("B3", "link3", "platform", pts["B3"], vwu, (1, 1, 1, 0, 1, 1)),
    ]
