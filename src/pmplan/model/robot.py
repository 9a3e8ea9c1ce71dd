"""The Robot: a robot file's parameters and its model as named CasADi Functions.

    robot = Robot.preset("paper")        # or Robot.from_file("my_robot.toml")
    pose = robot.inverse_kinematics(eta)          # eta = (z, theta, phi) [m, rad, rad]
    f = robot.actuation_forces(eta, eta_d, eta_dd)  # (3,) [N]; (n, 3) arrays give (n, 3)

The model's CasADi Functions (``robot.fn.<name>``, a RobotFunctions: ik, bodies,
maps, twists, inverse_dynamics, mass_matrix, bias, forward_dynamics, energy, noc) are
built once per robot; ``pmplan.model.functions`` lists their inputs and outputs.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from pmplan.errors import ConfigError, PoseError, SingularPoseError, UnreachablePoseError
from pmplan.model.functions import RobotFunctions, build_functions
from pmplan.model.kinematics import BODY_NAMES, POINT_NAMES
from pmplan.model.params import RobotParams, load_robot_params
from pmplan.model.presets import preset_path, robot_file

__all__ = ["Robot", "Pose", "KinematicMaps", "RobotFunctions", "BODY_NAMES", "POINT_NAMES"]

#: A pose is singular where 1/cond(J_q diag(1, 1/l3, 1/l3)) (angles scaled to lengths) is below.
SINGULAR_RCOND = 1e-6


@dataclass(frozen=True)
class Pose:
    """One pose of the manipulator (base axes, SI units).

    eta (3,) [m, rad, rad]; q (3,) actuator coordinates [m]; position (3,) P_m [m];
    rotation (3, 3) R_p; x, y parasitic translations [m]; points: A1..B3 (3,) [m];
    com: each body's mass centre (3,) [m]; frames: each body's rotation (3, 3);
    root_args (3,) [m^2]; reach_margin (3,) [-]; det_Jq: det(dq/deta) [m^2/rad^2].
    """

    eta: np.ndarray
    q: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    points: dict[str, np.ndarray]
    com: dict[str, np.ndarray]
    frames: dict[str, np.ndarray]
    root_args: np.ndarray
    reach_margin: np.ndarray
    det_Jq: float

    @property
    def x(self) -> float:
        """Parasitic translation along X [m]."""
        return float(self.position[0])

    @property
    def y(self) -> float:
        """Parasitic translation along Y [m]."""
        return float(self.position[1])


@dataclass(frozen=True)
class KinematicMaps:
    """Velocity maps at (eta, eta_d) and their time derivatives (suffix _d).

    K_p (6, 3): platform twist (P_m_d [m/s], omega [rad/s]) = K_p eta_d;
    J_q (3, 3): q_d = J_q eta_d; J_w[i] (3, 3): link i's angular velocity = J_w[i] eta_d.
    """

    K_p: np.ndarray
    J_q: np.ndarray
    J_w: tuple[np.ndarray, np.ndarray, np.ndarray]
    K_p_d: np.ndarray
    J_q_d: np.ndarray
    J_w_d: tuple[np.ndarray, np.ndarray, np.ndarray]


def _as_points(a: ArrayLike, name: str) -> tuple[np.ndarray, bool]:
    """(n, 3) float array and whether the input was a single (3,) vector."""
    arr = np.asarray(a, dtype=float)
    if arr.shape == (3,):
        return arr[None, :], True
    if arr.ndim == 2 and arr.shape[1] == 3:
        return arr, False
    raise ValueError(f"{name}: expected shape (3,) or (n, 3), got {arr.shape}")


def _single(a: ArrayLike, name: str) -> None:
    """Raise ValueError unless a is one (3,) vector (the method takes one state)."""
    if not _as_points(a, name)[1]:
        raise ValueError(f"{name}: this method takes one state (3,); use robot.fn for batches")


class Robot:
    """The 2PUR-PSR model of one robot file, as CasADi Functions (see module doc)."""

    def __init__(self, params: RobotParams) -> None:
        self.params = params
        self.fn: RobotFunctions = build_functions(params)

    @classmethod
    def from_file(cls, path: str | Path) -> Robot:
        """Load and validate a robot file (ConfigError on bad input), build its model.

        Besides the checks of ``load_robot_params``, the geometry must reach the
        workspace centre: otherwise ConfigError names the file, key 'geometry'
        and the lengths l1..l4 [m].
        """
        robot = cls(load_robot_params(path))
        centre = robot.params.workspace.centre
        try:
            robot.check_poses(centre)
        except PoseError as exc:
            g = robot.params.geometry
            raise ConfigError(
                path,
                "geometry",
                {"l1": g.l1, "l2": g.l2, "l3": g.l3, "l4": g.l4},
                "no reachable pose: the workspace centre (z, theta, phi) = "
                f"({centre[0]:.6g} m, {centre[1]:.6g} rad, {centre[2]:.6g} rad) is "
                f"{exc.reason}",
            ) from None
        return robot

    @classmethod
    def preset(cls, name: str) -> Robot:
        """A robot preset shipped with pmplan by name: "paper" or "physical"
        (``pmplan.model.presets.PRESETS``)."""
        return cls.from_file(preset_path(name))

    @classmethod
    def load(cls, ref: str | Path) -> Robot:
        """A preset name ("paper") or a robot file path."""
        return cls.from_file(robot_file(ref))

    def __repr__(self) -> str:
        return f"Robot({self.params.name!r}, from {self.params.source!r})"

    # ------------------------------------------------------------- Python API
    def check_poses(self, eta: ArrayLike) -> None:
        """Raise UnreachablePoseError / SingularPoseError for the first bad pose.

        eta: (3,) or (n, 3) [m, rad, rad].
        """
        pts, _ = _as_points(eta, "eta")
        if not np.all(np.isfinite(pts)):
            bad = pts[~np.all(np.isfinite(pts), axis=1)][0]
            raise UnreachablePoseError(bad, "not a finite number")
        out = self.fn.ik(pts.T)
        root_args = np.asarray(out[3]).reshape(3, -1)
        g = self.params.geometry
        scale = np.array([g.l3**2, g.l3**2, g.l4**2])[:, None]
        bad_reach = np.any(root_args < 0.0, axis=0)
        if np.any(bad_reach):
            k = int(np.argmax(bad_reach))
            which = ["link 1 (q1)", "link 2 (q2)", "link 3 (q3)"]
            neg = [which[i] for i in range(3) if root_args[i, k] < 0]
            raise UnreachablePoseError(
                pts[k], f"unreachable: {', '.join(neg)} cannot close the loop"
            )
        near = np.any(root_args < 1e-10 * scale, axis=0)
        J_all = np.asarray(self.fn.maps(pts.T, np.zeros_like(pts.T))[1])  # (3, 3n)
        Js = J_all.reshape(3, -1, 3).transpose(1, 0, 2) * np.array([1.0, 1.0 / g.l3, 1.0 / g.l3])
        finite = np.all(np.isfinite(Js), axis=(1, 2))
        rcond = np.zeros(len(Js))
        rcond[finite] = 1.0 / np.linalg.cond(Js[finite])  # batched over the poses
        bad = near | (rcond < SINGULAR_RCOND)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise SingularPoseError(pts[k], f"singular: dq/deta has rcond {rcond[k]:.3g}")

    def inverse_kinematics(self, eta: ArrayLike) -> Pose:
        """The pose at eta = (z, theta, phi) [m, rad, rad]; raises PoseError if bad."""
        pts, single = _as_points(eta, "eta")
        if not single:
            raise ValueError("inverse_kinematics takes one pose (3,); use fn.ik for batches")
        self.check_poses(pts)
        q, P, R, root_args, margin, det = (np.asarray(v) for v in self.fn.ik(pts[0]))
        com, frames, points = (np.asarray(v) for v in self.fn.bodies(pts[0]))
        return Pose(
            eta=pts[0].copy(),
            q=q.ravel(),
            position=P.ravel(),
            rotation=R,
            points={n: points[:, i] for i, n in enumerate(POINT_NAMES)},
            com={n: com[:, i] for i, n in enumerate(BODY_NAMES)},
            frames={n: frames[:, 3 * i : 3 * i + 3] for i, n in enumerate(BODY_NAMES)},
            root_args=root_args.ravel(),
            reach_margin=margin.ravel(),
            det_Jq=float(det.ravel()[0]),
        )

    def _eval(
        self, fn: ca.Function, arrays: list[ArrayLike], names: list[str], check: bool = True
    ) -> np.ndarray:
        """fn at the states ``arrays`` ((3,) or (n, 3) each, broadcast), after checking the
        poses arrays[0] (unless check is False): (3,) for one state, else (n, 3)."""
        pts = []
        single = True
        for a, n in zip(arrays, names, strict=True):
            p_, s = _as_points(a, n)
            pts.append(p_)
            single = single and s
        n = max(p_.shape[0] for p_ in pts)
        pts = [np.broadcast_to(p_, (n, 3)) for p_ in pts]
        if check:
            self.check_poses(pts[0])
        out = np.asarray(fn(*[p_.T for p_ in pts])).reshape(3, n).T
        return out[0] if single else out

    def actuation_forces(
        self, eta: ArrayLike, eta_d: ArrayLike, eta_dd: ArrayLike, check: bool = True
    ) -> np.ndarray:
        """Actuator forces f [N], (3,) or (n, 3), by the NOC closed form.

        eta [m, rad, rad], eta_d [m/s, rad/s], eta_dd [m/s^2, rad/s^2]: (3,) or (n, 3);
        check: raise PoseError for a bad pose first (False: the caller has checked).
        """
        return self._eval(
            self.fn.inverse_dynamics, [eta, eta_d, eta_dd], ["eta", "eta_d", "eta_dd"], check
        )

    def forward_dynamics(self, eta: ArrayLike, eta_d: ArrayLike, f: ArrayLike) -> np.ndarray:
        """eta_dd [m/s^2, rad/s^2] under actuator forces f [N]; (3,) or (n, 3)."""
        return self._eval(self.fn.forward_dynamics, [eta, eta_d, f], ["eta", "eta_d", "f"])

    def actuator_velocities(
        self, eta: ArrayLike, eta_d: ArrayLike, check: bool = True
    ) -> np.ndarray:
        """q_d = J_q eta_d [m/s]; (3,) or (n, 3); check: as ``actuation_forces``."""
        return self._eval(self._qd_fn, [eta, eta_d], ["eta", "eta_d"], check)

    @cached_property
    def _qd_fn(self) -> ca.Function:
        """(eta, eta_d) -> q_d = J_q eta_d [m/s], built on first use."""
        eta = ca.SX.sym("eta", 3)
        eta_d = ca.SX.sym("eta_d", 3)
        J_q = self.fn.maps(eta, eta_d)[1]
        return ca.Function("q_d", [eta, eta_d], [J_q @ eta_d])

    def mass_matrix(self, eta: ArrayLike) -> np.ndarray:
        """M_eta (3, 3), the reduced mass matrix (kinetic energy = eta_d^T M_eta eta_d / 2)."""
        _single(eta, "eta")
        self.check_poses(eta)
        return np.asarray(self.fn.mass_matrix(np.asarray(eta, float)))

    def energy(self, eta: ArrayLike, eta_d: ArrayLike) -> tuple[float, float]:
        """(kinetic, potential) energy [J] at one state."""
        _single(eta, "eta")
        _single(eta_d, "eta_d")
        self.check_poses(eta)
        k, v = self.fn.energy(np.asarray(eta, float), np.asarray(eta_d, float))
        return float(k), float(v)

    def kinematic_maps(self, eta: ArrayLike, eta_d: ArrayLike) -> KinematicMaps:
        """K_p, J_q, J_w1..3 and their time derivatives at one state."""
        _single(eta, "eta")
        _single(eta_d, "eta_d")
        self.check_poses(eta)
        out = [
            np.asarray(v) for v in self.fn.maps(np.asarray(eta, float), np.asarray(eta_d, float))
        ]
        return KinematicMaps(
            K_p=out[0],
            J_q=out[1],
            J_w=(out[2], out[3], out[4]),
            K_p_d=out[5],
            J_q_d=out[6],
            J_w_d=(out[7], out[8], out[9]),
        )

    def static_forces(self, eta: ArrayLike) -> np.ndarray:
        """Forces [N] that hold the robot at rest at eta: (3,) or (n, 3)."""
        pts, single = _as_points(eta, "eta")
        z = np.zeros_like(pts)
        out = self.actuation_forces(pts, z, z)
        return out[0] if single else out
