"""Numeric reactions and deformation at given states: solve_reactions, joint_reactions,
deformation (arrays in, typed results out; bad poses raise PoseError)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from pmplan.analysis.reactions.expressions import DEFAULT_COMPATIBILITY, JOINT_NAMES
from pmplan.analysis.reactions.functions import reaction_functions
from pmplan.model.robot import Robot

__all__ = ["Deformation", "Reactions", "deformation", "joint_reactions", "solve_reactions"]


@dataclass(frozen=True)
class Deformation:
    """Compatible deformation of links 1 and 2 (columns: link 1, link 2).

    deflection: (2,) or (n, 2), deflection of B_i along u [m];
    twist: (2,) or (n, 2), twist about the link axis A_i -> B_i [rad].
    """

    deflection: np.ndarray
    twist: np.ndarray


@dataclass(frozen=True)
class Reactions:
    """Joint reactions along samples (single state: leading axis dropped).

    wrenches: joint name -> (6,) or (n, 6) (F [N], M about the joint centre [N m], base
    axes, proximal on distal); f: (3,) or (n, 3) actuator forces [N]; deformation;
    compat_det: () or (n,), the conditions' sensitivity determinant [-] (0: singular).
    """

    wrenches: dict[str, np.ndarray]
    f: np.ndarray
    deformation: Deformation
    compat_det: np.ndarray


def _states(eta: ArrayLike, eta_d: ArrayLike, eta_dd: ArrayLike) -> tuple[list[np.ndarray], bool]:
    """The three arrays broadcast to (n, 3) each, and whether all were one (3,) state."""
    arrs = [np.asarray(a, dtype=float) for a in (eta, eta_d, eta_dd)]
    single = all(a.shape == (3,) for a in arrs)
    for a, n in zip(arrs, ("eta", "eta_d", "eta_dd"), strict=True):
        if not (a.shape == (3,) or (a.ndim == 2 and a.shape[1] == 3)):
            raise ValueError(f"{n}: expected shape (3,) or (n, 3), got {a.shape}")
    arrs = [np.atleast_2d(a) for a in arrs]
    n = max(a.shape[0] for a in arrs)
    return [np.broadcast_to(a, (n, 3)) for a in arrs], single


def solve_reactions(
    robot: Robot,
    eta: ArrayLike,
    eta_d: ArrayLike,
    eta_dd: ArrayLike,
    compatibility: str = DEFAULT_COMPATIBILITY,
) -> Reactions:
    """Every joint reaction, the actuator forces and the compatible deformation.

    eta [m, rad, rad], eta_d [m/s, rad/s], eta_dd [m/s^2, rad/s^2]: (3,) or (n, 3);
    compatibility: one of COMPATIBILITY.
    Raises UnreachablePoseError / SingularPoseError for a bad pose.
    """
    (e, ed, edd), single = _states(eta, eta_d, eta_dd)
    robot.check_poses(e)
    n = e.shape[0]
    fns = reaction_functions(robot, compatibility)
    W, f, dfl, tw, det = (np.asarray(v) for v in fns.reactions(e.T, ed.T, edd.T))
    W = W.reshape(6, n, 9)  # (6, 9n) -> per sample blocks of 9 columns
    wrenches = {name: W[:, :, j].T for j, name in enumerate(JOINT_NAMES)}
    f, dfl, tw, det = f.reshape(3, n).T, dfl.reshape(2, n).T, tw.reshape(2, n).T, det.ravel()
    if single:
        wrenches = {k: v[0] for k, v in wrenches.items()}
        f, dfl, tw, det = f[0], dfl[0], tw[0], det[0]
    return Reactions(wrenches, f, Deformation(dfl, tw), det)


def joint_reactions(
    robot: Robot,
    eta: ArrayLike,
    eta_d: ArrayLike,
    eta_dd: ArrayLike,
    compatibility: str = DEFAULT_COMPATIBILITY,
) -> dict[str, np.ndarray]:
    """Joint name (JOINT_NAMES) -> wrench (6,) or (n, 6): force [N] and moment about the
    joint centre [N m], base axes, exerted by the proximal on the distal body.

    eta [m, rad, rad], eta_d [m/s, rad/s], eta_dd [m/s^2, rad/s^2]: (3,) or (n, 3);
    compatibility: one of COMPATIBILITY.
    """
    return solve_reactions(robot, eta, eta_d, eta_dd, compatibility).wrenches


def deformation(
    robot: Robot,
    eta: ArrayLike,
    eta_d: ArrayLike,
    eta_dd: ArrayLike,
    compatibility: str = DEFAULT_COMPATIBILITY,
) -> Deformation:
    """Compatible deformation of links 1 and 2: deflection along u [m], twist [rad].

    eta [m, rad, rad], eta_d [m/s, rad/s], eta_dd [m/s^2, rad/s^2]: (3,) or (n, 3);
    compatibility: one of COMPATIBILITY.
    """
    (e, ed, edd), single = _states(eta, eta_d, eta_dd)
    robot.check_poses(e)
    n = e.shape[0]
    fns = reaction_functions(robot, compatibility)
    dfl, tw = (np.asarray(v) for v in fns.deformation(e.T, ed.T, edd.T))
    dfl, tw = dfl.reshape(2, n).T, tw.reshape(2, n).T
    return Deformation(dfl[0], tw[0]) if single else Deformation(dfl, tw)
