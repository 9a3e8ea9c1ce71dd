"""An independent multibody check of pmplan's actuator forces with Exudyn (paper Fig. 3).

The 2PUR-PSR is built in Exudyn from the robot file's parameters alone: seven
rigid bodies (Euler-parameter nodes at the mass centres, body axes and principal
inertias of MODEL.md), gravity as mass-proportional loads, and the joints of
MODEL.md as Exudyn generic joints. Nothing of pmplan's dynamics (NOC, mass
matrix, bias) is used; pmplan supplies only the motion to prescribe: the
actuator coordinates q(t) of its inverse kinematics (``robot.fn.ik``) and, for
the initial state, the pose and body velocities at t0.

Inverse dynamics, as a multibody code does it: each slider is driven along its
rail by a coordinate constraint q_i(t) - q_i(t0) on its node's displacement; the
engine integrates the differential-algebraic system (by default the trapezoidal
rule with velocity-level constraints; generalized-alpha at index 3 on request) and
the actuator force along +rail is minus that constraint's Lagrange multiplier.
A trajectory that does not start at rest gets a short run-in from rest
(``_with_run_in``), since the engine's initial accelerations assume drives that
start without acceleration.
The forward check removes the drives, applies pmplan's forces to the free sliders
as coordinate loads and integrates; the platform must follow the planned eta.

The over-constraint (MODEL.md): limbs 1 and 2 both constrain the platform's
translation along u and its rotation about Y x u, so two of the 41 joint
constraints are redundant. Here they are removed explicitly: the revolute joint
at B2 is replaced by a generic joint that frees the translation along u and the
rotations about u and w, keeping the two translations normal to u and one
rotation, about the platform's v (normal to u and never parallel to Y x u in the
workspace). Then 39 joint constraints + 3 drives = 42 = 7 x 6 and
``exudyn.solver.ComputeSystemDegreeOfFreedom`` finds 3 DOF, none redundant
(``model_dof``). The actuator forces and the reactions of limb 3 do not depend on
this split; those of B1 and B2 do (the compatibility conditions decide them).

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

Exudyn is imported lazily (inside the functions), so pmplan works without it.
This is the only module of pmplan that imports exudyn.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from dataclasses import dataclass, field, replace

import numpy as np

from pmplan.errors import PmplanError
from pmplan.model.kinematics import BODY_NAMES
from pmplan.model.robot import Robot
from pmplan.motion.trajectory import Trajectory

__all__ = [
    "LIMB3_JOINTS",
    "CrosscheckError",
    "EngineSettings",
    "InverseResult",
    "ForwardResult",
    "Motion",
    "engine_inverse_dynamics",
    "engine_forward_check",
    "model_dof",
    "body_poses",
    "exudyn_available",
]

RAIL_AXIS = (1, 1, 0)  # coordinate index of each slider's rail: Y, Y, X
#: The joints of limb 3, whose reactions do not depend on the split of the redundancy.
LIMB3_JOINTS = ("P3", "A3", "B3")


class CrosscheckError(PmplanError, RuntimeError):
    """The multibody engine failed (solver did not converge) or is not installed."""


def exudyn_available() -> bool:
    """True if the exudyn package can be imported."""
    try:
        import exudyn  # noqa: F401
    except ImportError:
        return False
    return True


def _exudyn():
    try:
        import exudyn
        import exudyn.itemInterface as items
        import exudyn.rigidBodyUtilities as rbu
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise CrosscheckError(
            "the cross-check needs the 'exudyn' package (pip install exudyn)"
        ) from exc
    return exudyn, items, rbu


# ---------------------------------------------------------------------- settings
@dataclass(frozen=True)
class EngineSettings:
    """Exudyn solver settings of one run.

    step: time step h [s] (the grid is uniform; rounded so that it divides the
    duration);
    method: "trapezoidal" (Newmark beta = 1/4, gamma = 1/2 with the constraints on
    velocity level, index 2: multipliers converge as h^2 from the first step on) or
    "genalpha" (generalized-alpha, index 3: the multipliers carry an O(h) start-up
    transient where the motion starts with a jump in jerk, as (49) does);
    spectral_radius: generalized-alpha rho_inf (0.9 is Exudyn's default; a smaller
    value damps the start-up transient sooner); unused by "trapezoidal";
    newton_rel_tol, newton_abs_tol: Newton's relative and absolute tolerances;
    b2_kept_axis: the one rotation the relaxed joint at B2 keeps constrained, "v"
    (the platform's v, default) or "link" (link 2's axis): another split of the
    redundancy, which must leave the actuator forces and limb 3's reactions unchanged;
    or "revolute": the plain revolute joint with its two redundant constraints, left
    to the engine (singular Jacobian accepted; only with method "genalpha").
    """

    step: float = 1.25e-3
    method: str = "trapezoidal"
    spectral_radius: float = 0.5
    newton_rel_tol: float = 1e-10
    newton_abs_tol: float = 1e-12
    max_newton_iterations: int = 25
    b2_kept_axis: str = "v"

    def with_changes(self, **kw) -> EngineSettings:
        """A copy with some fields replaced."""
        return replace(self, **kw)


# ------------------------------------------------------------------------ motion
class Motion:
    """eta(t) and its derivatives at any t in [t0, t1], from a sampled Trajectory.

    Between samples, the quintic Hermite polynomial through eta, eta_d and eta_dd
    at both ends (C2, and exact for a quintic such as the paper's (49)).
    """

    def __init__(self, traj: Trajectory):
        self.t = np.asarray(traj.t, float)
        self.eta = np.asarray(traj.eta, float)
        self.eta_d = np.asarray(traj.eta_d, float)
        self.eta_dd = np.asarray(traj.eta_dd, float)
        if self.t.ndim != 1 or self.t.size < 2 or not np.all(np.diff(self.t) > 0):
            raise ValueError("Motion: t must be (n,) strictly increasing, n >= 2")

    @property
    def t0(self) -> float:
        return float(self.t[0])

    @property
    def t1(self) -> float:
        return float(self.t[-1])

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(eta, eta_d, eta_dd) at time t [s], (3,) each."""
        t = min(max(float(t), self.t0), self.t1)
        k = int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 2))
        h = self.t[k + 1] - self.t[k]
        s = (t - self.t[k]) / h
        p0, v0, a0 = self.eta[k], self.eta_d[k] * h, self.eta_dd[k] * h * h
        p1, v1, a1 = self.eta[k + 1], self.eta_d[k + 1] * h, self.eta_dd[k + 1] * h * h
        # quintic Hermite basis on s in [0, 1]
        s2, s3, s4, s5 = s * s, s**3, s**4, s**5
        H = np.array(
            [
                [1 - 10 * s3 + 15 * s4 - 6 * s5, s - 6 * s3 + 8 * s4 - 3 * s5,
                 0.5 * (s2 - 3 * s3 + 3 * s4 - s5), 10 * s3 - 15 * s4 + 6 * s5,
                 -4 * s3 + 7 * s4 - 3 * s5, 0.5 * (s3 - 2 * s4 + s5)],
                [-30 * s2 + 60 * s3 - 30 * s4, 1 - 18 * s2 + 32 * s3 - 15 * s4,
                 0.5 * (2 * s - 9 * s2 + 12 * s3 - 5 * s4), 30 * s2 - 60 * s3 + 30 * s4,
                 -12 * s2 + 28 * s3 - 15 * s4, 0.5 * (3 * s2 - 8 * s3 + 5 * s4)],
                [-60 * s + 180 * s2 - 120 * s3, -36 * s + 96 * s2 - 60 * s3,
                 0.5 * (2 - 18 * s + 36 * s2 - 20 * s3), 60 * s - 180 * s2 + 120 * s3,
                 -24 * s + 84 * s2 - 60 * s3, 0.5 * (6 * s - 24 * s2 + 20 * s3)],
            ]
        )  # fmt: skip
        Y = np.vstack([p0, v0, a0, p1, v1, a1])  # (6, 3)
        out = H @ Y
        return out[0], out[1] / h, out[2] / (h * h)


# --------------------------------------------------------------- body geometry
@dataclass(frozen=True)
class BodyPoses:
    """Mass centres (3,) [m] and rotations (3, 3) of the bodies, and the joint points."""

    com: dict[str, np.ndarray]
    rot: dict[str, np.ndarray]
    points: dict[str, np.ndarray]
    q: np.ndarray


def body_poses(robot: Robot, eta) -> BodyPoses:
    """The seven bodies' poses at eta, from q, P_m, R_p of pmplan's inverse kinematics.

    The body frames are formed here from MODEL.md (not from pmplan's ``bodies``):
    sliders parallel to the base, mass centre at A_i + r_S; link i (1, 2): z along
    A_i -> B_i, x = u, y = z x x; link 3: z along A3 -> B3, y = v, x = y x z;
    platform (u, v, w) at P_m.
    """
    p = robot.params
    g = p.geometry
    q, P, R = (np.asarray(v, float) for v in robot.fn.ik(np.asarray(eta, float))[:3])
    q, P = q.ravel(), P.ravel()
    u, v = R[:, 0], R[:, 1]
    pts = {
        "A1": np.array([0.0, q[0], 0.0]),
        "A2": np.array([0.0, q[1], 0.0]),
        "A3": np.array([q[2], 0.0, 0.0]),
        "B1": P + g.l1 * v,
        "B2": P - g.l1 * v,
        "B3": P + g.l2 * u,
    }
    com: dict[str, np.ndarray] = {}
    rot: dict[str, np.ndarray] = {}
    r_s = np.asarray(p.slider.com, float)
    for i in (1, 2, 3):
        com[f"slider{i}"] = pts[f"A{i}"] + r_s
        rot[f"slider{i}"] = np.eye(3)
    for i in (1, 2):
        a, b = pts[f"A{i}"], pts[f"B{i}"]
        zb = (b - a) / np.linalg.norm(b - a)
        yb = np.cross(zb, u)
        rot[f"link{i}"] = np.column_stack([u, yb / np.linalg.norm(yb), zb])
        com[f"link{i}"] = a + p.link12.com * zb
    a, b = pts["A3"], pts["B3"]
    zb = (b - a) / np.linalg.norm(b - a)
    xb = np.cross(v, zb)
    rot["link3"] = np.column_stack([xb / np.linalg.norm(xb), v, zb])
    com["link3"] = a + p.link3.com * zb
    com["platform"], rot["platform"] = P, R
    return BodyPoses(com=com, rot=rot, points=pts, q=q)


def _body_twists(robot: Robot, motion: Motion, t: float) -> dict[str, np.ndarray]:
    """Each body's (v_com, omega) (6,) at t, by central differences of body_poses."""
    dt = 1e-6 * max(motion.t1 - motion.t0, 1e-3)
    ta = max(t - dt, motion.t0)
    tb = min(t + dt, motion.t1)
    pa = body_poses(robot, motion(ta)[0])
    pb = body_poses(robot, motion(tb)[0])
    out = {}
    for n in BODY_NAMES:
        v = (pb.com[n] - pa.com[n]) / (tb - ta)
        W = (pb.rot[n] - pa.rot[n]) / (tb - ta) @ (0.5 * (pa.rot[n] + pb.rot[n])).T
        out[n] = np.concatenate(
            [v, 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])]
        )
    return out


def eta_from_platform(position, rotation) -> tuple[np.ndarray, float]:
    """(z, theta, phi) [m, rad, rad] and psi [rad] of a platform pose (R = R_Z R_Y R_X)."""
    R = np.asarray(rotation, float).reshape(3, 3)
    theta = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    phi = math.atan2(R[2, 1], R[2, 2])
    psi = math.atan2(R[1, 0], R[0, 0])
    return np.array([float(np.asarray(position).ravel()[2]), theta, phi]), psi


# ------------------------------------------------------------------ the model
@contextlib.contextmanager
def _quiet_stdout():
    """Silence output written by Exudyn's C++ core to fd 1 (e.g. its inertia warnings)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, fd)
        os.close(saved)


@dataclass
class _Model:
    """Handles of one Exudyn model (internal)."""

    SC: object
    mbs: object
    nodes: dict[str, object]
    bodies: dict[str, object]
    joints: dict[str, object]
    drives: list
    j0_local: dict[str, object] = field(default_factory=dict)
    joint_markers: dict[str, tuple] = field(default_factory=dict)
    sensors: dict[str, object] = field(default_factory=dict)
    q0: np.ndarray | None = None


#: Generic-joint definitions: name, proximal body, distal body, point, frame, constrained axes.
def _joint_table(poses: BodyPoses, b2_kept_axis: str = "v"):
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
    b2_axes = [1, 1, 1, 0, 1, 1] if b2_kept_axis == "revolute" else [1, 1, 0, 1, 0, 0]
    return [
        ("A1", "slider1", "link1", pts["A1"], U_frame, [1, 1, 1, 1, 0, 0]),
        ("A2", "slider2", "link2", pts["A2"], U_frame, [1, 1, 1, 1, 0, 0]),
        ("A3", "slider3", "link3", pts["A3"], np.eye(3), [1, 1, 1, 0, 0, 0]),
        ("B1", "link1", "platform", pts["B1"], R, [1, 1, 1, 0, 1, 1]),
        # B2: redundancy removed: free along u (z) and about w (y), u (z); keeps rotation about v
        ("B2", "link2", "platform", pts["B2"], B2_frame, b2_axes),
        ("B3", "link3", "platform", pts["B3"], vwu, [1, 1, 1, 0, 1, 1]),
    ]


def _local_points(p) -> dict[tuple[str, str], np.ndarray]:
    """Joint centres in body axes about each mass centre [m], from the parameters alone."""
    g = p.geometry
    r_s = np.asarray(p.slider.com, float)
    a12, a3 = p.link12.com, p.link3.com
    out = {}
    for i in (1, 2, 3):
        out[(f"slider{i}", f"A{i}")] = -r_s
    for i in (1, 2):
        out[(f"link{i}", f"A{i}")] = np.array([0.0, 0.0, -a12])
        out[(f"link{i}", f"B{i}")] = np.array([0.0, 0.0, g.l3 - a12])
    out[("link3", "A3")] = np.array([0.0, 0.0, -a3])
    out[("link3", "B3")] = np.array([0.0, 0.0, g.l4 - a3])
    out[("platform", "B1")] = np.array([0.0, g.l1, 0.0])
    out[("platform", "B2")] = np.array([0.0, -g.l1, 0.0])
    out[("platform", "B3")] = np.array([g.l2, 0.0, 0.0])
    return out


def _build(robot: Robot, motion: Motion, forces=None, b2_kept_axis: str = "v") -> _Model:
    """Exudyn model at motion(t0); drives on the sliders, or loads forces(t) (3,) if given."""
    exu, it, rbu = _exudyn()
    p = robot.params
    t0 = motion.t0
    eta0 = motion(t0)[0]
    poses = body_poses(robot, eta0)
    twists = _body_twists(robot, motion, t0)
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    ground = mbs.AddObject(it.ObjectGround(referencePosition=[0.0, 0.0, 0.0]))
    mass_props = {
        "slider": p.slider,
        "link1": p.link12,
        "link2": p.link12,
        "link3": p.link3,
        "platform": p.platform,
    }
    nodes, bodies = {}, {}
    for name in BODY_NAMES:
        body = mass_props["slider" if name.startswith("slider") else name]
        ep = rbu.RotationMatrix2EulerParameters(poses.rot[name])
        omega = twists[name][3:]
        ep_t = rbu.AngularVelocity2EulerParameters_t(omega, ep)
        nodes[name] = mbs.AddNode(
            it.NodeRigidBodyEP(
                referenceCoordinates=list(poses.com[name]) + list(ep),
                initialVelocities=list(twists[name][:3]) + list(ep_t),
            )
        )
        Ixx, Iyy, Izz = body.inertia
        bodies[name] = mbs.AddObject(
            it.ObjectRigidBody(
                mass=body.mass,
                inertia=[Ixx, Iyy, Izz, 0.0, 0.0, 0.0],
                centerOfMass=[0.0, 0.0, 0.0],
                nodeNumber=nodes[name],
            )
        )
        mk = mbs.AddMarker(it.MarkerBodyMass(bodyNumber=bodies[name]))
        mbs.AddLoad(it.LoadMassProportional(markerNumber=mk, loadVector=[0.0, 0.0, -p.g]))

    local_points = _local_points(p)

    def rigid_marker(body_name: str | None, point, frame, point_name: str | None = None):
        if body_name is None:
            return mbs.AddMarker(
                it.MarkerBodyRigid(
                    bodyNumber=ground, localHT=exu.HT(rotation=frame, translation=point)
                )
            )
        Rb = poses.rot[body_name]
        # joint points in body axes from the robot file's parameters, not from the pose
        local = local_points[(body_name, point_name)] if point_name else np.zeros(3)
        return mbs.AddMarker(
            it.MarkerBodyRigid(
                bodyNumber=bodies[body_name],
                localHT=exu.HT(rotation=Rb.T @ frame, translation=local),
            )
        )

    joints, joint_markers = {}, {}
    for i in (1, 2, 3):
        axes = [1, 1, 1, 1, 1, 1]
        axes[RAIL_AXIS[i - 1]] = 0
        c = poses.com[f"slider{i}"]
        m0 = rigid_marker(None, c, np.eye(3))
        m1 = rigid_marker(f"slider{i}", c, np.eye(3))
        joint_markers[f"P{i}"] = (m0, m1)
        joints[f"P{i}"] = mbs.AddObject(
            it.ObjectJointGeneric(markerNumbers=[m0, m1], constrainedAxes=axes)
        )
    j0_local = {"P1": None, "P2": None, "P3": None}
    for name, b0, b1, point, frame, axes in _joint_table(poses, b2_kept_axis):
        j0_local[name] = (b0, poses.rot[b0].T @ frame, b1, poses.rot[b1].T @ frame, axes)
        m0 = rigid_marker(b0, point, frame, name)
        m1 = rigid_marker(b1, point, frame, name)
        joint_markers[name] = (m0, m1)
        joints[name] = mbs.AddObject(
            it.ObjectJointGeneric(markerNumbers=[m0, m1], constrainedAxes=axes)
        )

    model = _Model(
        SC=SC,
        mbs=mbs,
        nodes=nodes,
        bodies=bodies,
        joints=joints,
        drives=[],
        j0_local=j0_local,
        joint_markers=joint_markers,
    )
    q0 = poses.q.copy()
    model.q0 = q0
    ground_node = mbs.AddNode(it.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
    mg = mbs.AddMarker(it.MarkerNodeCoordinate(nodeNumber=ground_node, coordinate=0))
    rail_markers = [
        mbs.AddMarker(
            it.MarkerNodeCoordinate(nodeNumber=nodes[f"slider{i}"], coordinate=RAIL_AXIS[i - 1])
        )
        for i in (1, 2, 3)
    ]
    if forces is None:
        qfun = _ActuatorMotion(robot, motion)
        for i in range(3):

            def offset(mbs_, t, item, lOffset, i=i):
                return float(qfun(t)[0][i] - q0[i])

            def offset_t(mbs_, t, item, lOffset, i=i):
                return float(qfun(t)[1][i])

            model.drives.append(
                mbs.AddObject(
                    it.CoordinateConstraint(
                        markerNumbers=[mg, rail_markers[i]],
                        offsetUserFunction=offset,
                        offsetUserFunction_t=offset_t,
                    )
                )
            )
    else:
        for i in range(3):

            def load(mbs_, t, value, i=i):
                return float(forces(t)[i])

            mbs.AddLoad(it.LoadCoordinate(markerNumber=rail_markers[i], loadUserFunction=load))
    return model


class _ActuatorMotion:
    """q(t) [m] and q_d(t) [m/s] of pmplan's inverse kinematics, cached per time."""

    def __init__(self, robot: Robot, motion: Motion):
        self.robot = robot
        self.motion = motion
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        hit = self._cache.get(t)
        if hit is None:
            eta, eta_d, _ = self.motion(t)
            q = np.asarray(self.robot.fn.ik(eta)[0]).ravel()
            J_q = np.asarray(self.robot.fn.maps(eta, eta_d)[1])
            hit = (q, J_q @ eta_d)
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[t] = hit
        return hit


def _settings(exu, s: EngineSettings, t0: float, t1: float, n_steps: int):
    ss = exu.SimulationSettings()
    ss.timeIntegration.startTime = t0
    ss.timeIntegration.endTime = t1
    ss.timeIntegration.numberOfSteps = n_steps
    ga = ss.timeIntegration.generalizedAlpha
    if s.method == "trapezoidal":
        ga.useNewmark = True
        ga.newmarkBeta = 0.25
        ga.newmarkGamma = 0.5
        ga.useIndex2Constraints = True
    elif s.method == "genalpha":
        ga.useNewmark = False
        ga.useIndex2Constraints = False
        ga.spectralRadius = s.spectral_radius
    else:
        raise ValueError(f"EngineSettings.method: {s.method!r} is not 'trapezoidal' or 'genalpha'")
    ss.timeIntegration.generalizedAlpha.computeInitialAccelerations = True
    ss.timeIntegration.newton.relativeTolerance = s.newton_rel_tol
    ss.timeIntegration.newton.absoluteTolerance = s.newton_abs_tol
    ss.timeIntegration.newton.maxIterations = s.max_newton_iterations
    ss.timeIntegration.newton.useModifiedNewton = True
    ss.timeIntegration.verboseMode = 0
    ss.timeIntegration.adaptiveStep = False
    if s.b2_kept_axis == "revolute":
        # redundant constraints: the engine's own treatment, a singular Jacobian accepted by
        # the dense Eigen solver (Newton diverges with the default one). Index 2 fails here.
        if s.method != "genalpha":
            raise ValueError(
                "b2_kept_axis='revolute' (redundant constraints) needs method='genalpha'"
            )
        ss.linearSolver.ignoreSingularJacobian = True
        ss.linearSolver.solverType = exu.LinearSolverType.EigenDense
    ss.solution.file.write = False
    ss.solution.sensors.writePeriod = 0.5 * (t1 - t0) / n_steps
    ss.show.statistics = False
    ss.show.computationTime = False
    return ss


def _n_steps(motion: Motion, step: float) -> int:
    return max(1, int(math.ceil((motion.t1 - motion.t0) / step - 1e-9)))


def _run(model: _Model, settings: EngineSettings, motion: Motion, quiet: bool, n=None) -> int:
    exu, _, _ = _exudyn()
    n = n or _n_steps(motion, settings.step)
    ss = _settings(exu, settings, motion.t0, motion.t1, n)
    with _quiet_stdout() if quiet else contextlib.nullcontext():
        model.mbs.Assemble()
        ok = model.mbs.SolveDynamic(ss, solverType=exu.DynamicSolverType.GeneralizedAlpha)
    if not ok:
        raise CrosscheckError(
            f"Exudyn's generalized-alpha solver failed (step {settings.step:g} s, "
            f"spectral radius {settings.spectral_radius:g})"
        )
    return n


def _stored(mbs, sensor, t_expected: np.ndarray) -> np.ndarray:
    """Sensor data (n, k) at the expected step times (rows matched by time)."""
    data = np.asarray(mbs.GetSensorStoredData(sensor))
    idx = np.searchsorted(data[:, 0], t_expected - 1e-9 * max(1.0, abs(t_expected[-1])))
    idx = np.clip(idx, 0, data.shape[0] - 1)
    if not np.allclose(data[idx, 0], t_expected, rtol=0, atol=1e-9):
        raise CrosscheckError("engine sensor times do not match the step grid")
    return data[idx, 1:]


def _add_platform_sensors(model: _Model) -> None:
    exu, it, _ = _exudyn()
    node = model.nodes["platform"]
    for key, var in (
        ("P", exu.OutputVariableType.Position),
        ("R", exu.OutputVariableType.RotationMatrix),
    ):
        model.sensors[key] = model.mbs.AddSensor(
            it.SensorNode(
                nodeNumber=node, outputVariableType=var, storeInternal=True, writeToFile=False
            )
        )


def _platform_eta(model: _Model, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    P = _stored(model.mbs, model.sensors["P"], t)
    R = _stored(model.mbs, model.sensors["R"], t)
    out = [eta_from_platform(P[k], R[k]) for k in range(t.size)]
    return np.array([o[0] for o in out]), np.array([o[1] for o in out])


# ------------------------------------------------------------------- results
@dataclass
class InverseResult:
    """Actuator forces along a motion: pmplan's (NOC) and Exudyn's (multipliers).

    t (n,) [s] the engine's step grid; f_model, f_engine (n, 3) [N]; eta_engine (n, 3)
    the platform's (z, theta, phi) in the engine [m, rad, rad]; eta_plan (n, 3);
    limb3: the engine's reactions of P3, A3, B3 in base axes, {joint: (F (n, 3) [N],
    M (n, 3) [N m] about the joint centre)}, exerted by the proximal on the distal body.
    """

    t: np.ndarray
    f_model: np.ndarray
    f_engine: np.ndarray
    eta_engine: np.ndarray
    eta_plan: np.ndarray
    limb3: dict[str, tuple[np.ndarray, np.ndarray]]
    settings: EngineSettings
    n_steps: int

    @property
    def peak(self) -> float:
        """Largest |f| of pmplan's forces over all actuators and samples [N]."""
        return float(np.abs(self.f_model).max())

    @property
    def max_abs_diff(self) -> np.ndarray:
        """(3,) largest |f_engine - f_model| per actuator [N]."""
        return np.abs(self.f_engine - self.f_model).max(axis=0)

    @property
    def rel_max_diff(self) -> float:
        """max |f_engine - f_model| over actuators and samples, / peak |f| [-]."""
        return float(self.max_abs_diff.max() / self.peak)


@dataclass
class ForwardResult:
    """Platform motion under pmplan's forces on free sliders.

    t (n,) [s]; eta_engine, eta_plan (n, 3) [m, rad, rad]; psi (n,) the engine's
    platform rotation about Z [rad] (loop closure keeps it 0); pos_error (n,) [m]:
    |P_m engine - P_m plan|; ang_error (n,) [rad]: rotation angle of R_plan^T R_engine.
    """

    t: np.ndarray
    eta_engine: np.ndarray
    eta_plan: np.ndarray
    psi: np.ndarray
    pos_error: np.ndarray
    ang_error: np.ndarray
    settings: EngineSettings
    n_steps: int

    @property
    def max_pos_error(self) -> float:
        """[m]"""
        return float(self.pos_error.max())

    @property
    def max_ang_error(self) -> float:
        """[rad]"""
        return float(self.ang_error.max())


#: Rotation constraint equations of Exudyn's generic joint, per set of constrained
#: rotation axes: for multiplier k, the pair (axis of joint frame 0, axis of frame 1)
#: whose dot product is held at zero (Exudyn's documentation of ObjectJointGeneric).
_ROTATION_EQUATIONS = {
    (1, 1, 1): ((2, 1), (2, 0), (0, 1)),  # z0.y1, z0.x1, x0.y1
    (0, 1, 1): (None, (0, 1), (0, 2)),  # revolute about x: x0.y1, x0.z1 (B1, B3)
    (1, 0, 0): ((1, 2), None, None),  # universal: y0.z1
    (0, 0, 0): (None, None, None),
}


def _limb3_reactions(model: _Model, t: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Reactions of P3, A3, B3 in base axes on the distal body, moment about the joint centre.

    Exudyn's generic joint reports its multipliers: ForceLocal (3,) in joint frame 0
    and TorqueLocal (3,), the multipliers of the rotation equations a_k . b_k = 0
    (a_k in frame 0, b_k in frame 1), not a torque vector. With Exudyn's sign
    (M q_dd + C_q^T lambda = f) the force on the distal body is -J0 F_local and the
    moment is -sum_k lambda_k (b_k x a_k), the gradient of a_k . b_k with respect to
    the distal body's rotation. (Checked against Newton-Euler of slider 3 and link 3.)
    """
    mbs = model.mbs
    out = {}
    n = t.size
    for j in LIMB3_JOINTS:
        F = _stored(mbs, model.sensors[f"{j}F"], t)
        lam = _stored(mbs, model.sensors[f"{j}M"], t)
        if model.j0_local[j] is None:  # P3: frame 0 on the ground, frame 1 on the slider
            J0 = np.broadcast_to(np.eye(3), (n, 3, 3))
            J1 = _stored(mbs, model.sensors["R_slider3"], t).reshape(-1, 3, 3)
            rot_axes = (1, 1, 1)
        else:
            b0, local0, b1, local1, axes = model.j0_local[j]
            J0 = _stored(mbs, model.sensors[f"R_{b0}"], t).reshape(-1, 3, 3) @ local0
            J1 = _stored(mbs, model.sensors[f"R_{b1}"], t).reshape(-1, 3, 3) @ local1
            rot_axes = tuple(axes[3:])
        force = -np.einsum("kij,kj->ki", J0, F)
        moment = np.zeros((n, 3))
        for k, pair in enumerate(_ROTATION_EQUATIONS[rot_axes]):
            if pair is not None:
                a, b = J0[:, :, pair[0]], J1[:, :, pair[1]]
                moment -= lam[:, k : k + 1] * np.cross(b, a)
        out[j] = (force, moment)
    return out


#: Run-in before a trajectory that does not start at rest [s] (see _with_run_in).
RUN_IN = 0.05


def _with_run_in(robot: Robot, motion: Motion, h: float) -> tuple[Motion, int]:
    """The motion to prescribe in the engine, and the number of run-in steps of size h.

    Exudyn's initial accelerations assume that prescribed offsets start without
    acceleration; a trajectory that starts moving or accelerating would leave a
    persistent start-up error in the multipliers (50 N for (49) started at 0.1 s).
    Such a trajectory gets a run-in of about RUN_IN seconds: the quintic Hermite
    segment from rest at eta_a = eta0 - eta_d0 T/2 + eta_dd0 T^2/12 to the state at
    t0, so the engine starts at rest; results are reported from t0 on.
    """
    eta0, eta_d0, eta_dd0 = motion(motion.t0)
    if not (np.any(eta_d0 != 0.0) or np.any(eta_dd0 != 0.0)):
        return motion, 0
    n_pre = max(1, int(math.ceil(RUN_IN / h - 1e-9)))
    T = n_pre * h
    eta_a = eta0 - eta_d0 * T / 2 + eta_dd0 * T**2 / 12
    ext = Motion(
        Trajectory(
            t=np.concatenate([[motion.t0 - T], motion.t]),
            eta=np.vstack([eta_a, motion.eta]),
            eta_d=np.vstack([np.zeros(3), motion.eta_d]),
            eta_dd=np.vstack([np.zeros(3), motion.eta_dd]),
        )
    )
    robot.check_poses(np.array([ext(t)[0] for t in np.linspace(ext.t0, motion.t0, 21)]))
    return ext, n_pre


def _as_motion(traj) -> Motion:
    return traj if isinstance(traj, Motion) else Motion(traj)


def _model_forces(robot: Robot, motion: Motion, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    states = [motion(tk) for tk in t]
    eta = np.array([s[0] for s in states])
    eta_d = np.array([s[1] for s in states])
    eta_dd = np.array([s[2] for s in states])
    return robot.actuation_forces(eta, eta_d, eta_dd), eta


def engine_inverse_dynamics(
    robot: Robot, traj, settings: EngineSettings | None = None, quiet: bool = True
) -> InverseResult:
    """Exudyn's actuator forces along a trajectory, with pmplan's beside them.

    traj: a Trajectory (or Motion); settings: EngineSettings (default: trapezoidal,
    index 2, h = 1.25 ms, rounded so that it divides the duration); quiet: silence
    Exudyn's console output. Returns an InverseResult on the engine's step grid
    over [t0, t1]. Raises PoseError for a bad pose, CrosscheckError if the engine fails.
    """
    exu, it, _ = _exudyn()
    settings = settings or EngineSettings()
    motion = _as_motion(traj)
    robot.check_poses(motion.eta)
    n_main = _n_steps(motion, settings.step)
    h = (motion.t1 - motion.t0) / n_main
    engine_motion, n_pre = _with_run_in(robot, motion, h)
    model = _build(robot, engine_motion, b2_kept_axis=settings.b2_kept_axis)
    mbs = model.mbs
    for i, d in enumerate(model.drives):
        model.sensors[f"f{i + 1}"] = mbs.AddSensor(
            it.SensorObject(
                objectNumber=d,
                outputVariableType=exu.OutputVariableType.Force,
                storeInternal=True,
                writeToFile=False,
            )
        )
    for name in ("slider3", "link3", "platform"):
        model.sensors[f"R_{name}"] = mbs.AddSensor(
            it.SensorNode(
                nodeNumber=model.nodes[name],
                outputVariableType=exu.OutputVariableType.RotationMatrix,
                storeInternal=True,
                writeToFile=False,
            )
        )
    for j in LIMB3_JOINTS:
        for key, var in (
            ("F", exu.OutputVariableType.ForceLocal),
            ("M", exu.OutputVariableType.TorqueLocal),
        ):
            model.sensors[f"{j}{key}"] = mbs.AddSensor(
                it.SensorObject(
                    objectNumber=model.joints[j],
                    outputVariableType=var,
                    storeInternal=True,
                    writeToFile=False,
                )
            )
    _add_platform_sensors(model)
    _run(model, settings, engine_motion, quiet, n=n_pre + n_main)
    n = n_main
    t = engine_motion.t0 + h * np.arange(n_pre, n_pre + n_main + 1)
    t[-1] = motion.t1
    f_engine = -np.column_stack([_stored(mbs, model.sensors[f"f{i}"], t)[:, 0] for i in (1, 2, 3)])
    eta_engine, _ = _platform_eta(model, t)
    f_model, eta_plan = _model_forces(robot, motion, t)
    limb3 = _limb3_reactions(model, t)
    return InverseResult(
        t=t,
        f_model=f_model,
        f_engine=f_engine,
        eta_engine=eta_engine,
        eta_plan=eta_plan,
        limb3=limb3,
        settings=settings,
        n_steps=n,
    )


def engine_forward_check(
    robot: Robot, traj, settings: EngineSettings | None = None, quiet: bool = True
) -> ForwardResult:
    """Integrate the free robot under pmplan's actuator forces; compare the platform with the plan.

    The forces are pmplan's inverse dynamics evaluated along the motion at each
    time the engine asks for (open loop: nothing corrects the drift, which is the
    integration error, ~h^2). settings default: h = 0.1 ms, rho_inf = 0.5.
    """
    settings = settings or EngineSettings(step=1e-4)
    motion = _as_motion(traj)
    robot.check_poses(motion.eta)
    cache: dict[float, np.ndarray] = {}

    def forces(t: float) -> np.ndarray:
        f = cache.get(t)
        if f is None:
            eta, eta_d, eta_dd = motion(t)
            f = np.asarray(robot.fn.inverse_dynamics(eta, eta_d, eta_dd)).ravel()
            if len(cache) > 64:
                cache.clear()
            cache[t] = f
        return f

    model = _build(robot, motion, forces=forces, b2_kept_axis=settings.b2_kept_axis)
    _add_platform_sensors(model)
    n = _run(model, settings, motion, quiet)
    t = np.linspace(motion.t0, motion.t1, n + 1)
    eta_engine, psi = _platform_eta(model, t)
    P_eng = _stored(model.mbs, model.sensors["P"], t)
    R_eng = _stored(model.mbs, model.sensors["R"], t)
    eta_plan = np.array([motion(tk)[0] for tk in t])
    ik = robot.fn.ik(eta_plan.T)
    P_plan = np.asarray(ik[1]).T
    R_plan = np.asarray(ik[2]).reshape(3, -1)
    ang = np.empty(t.size)
    for k in range(t.size):
        Rp = R_plan[:, 3 * k : 3 * k + 3]
        Re = R_eng[k].reshape(3, 3)
        c = 0.5 * (np.trace(Rp.T @ Re) - 1.0)
        ang[k] = math.acos(max(-1.0, min(1.0, c)))
    return ForwardResult(
        t=t,
        eta_engine=eta_engine,
        eta_plan=eta_plan,
        psi=psi,
        pos_error=np.linalg.norm(P_eng - P_plan, axis=1),
        ang_error=ang,
        settings=settings,
        n_steps=n,
    )


def model_dof(robot: Robot, eta, b2_kept_axis: str = "v") -> dict:
    """Exudyn's count of the model at pose eta (3,), without drives: degreeOfFreedom
    and redundantConstraints (3 and 0 expected), by SVD of the constraint Jacobian."""
    exu, _, _ = _exudyn()
    eta = np.asarray(eta, float)
    traj = Trajectory(
        t=np.array([0.0, 1.0]), eta=np.vstack([eta, eta]),
        eta_d=np.zeros((2, 3)), eta_dd=np.zeros((2, 3)),
    )  # fmt: skip
    model = _build(robot, Motion(traj), forces=lambda t: np.zeros(3), b2_kept_axis=b2_kept_axis)
    with _quiet_stdout():
        model.mbs.Assemble()
        out = exu.solver.ComputeSystemDegreeOfFreedom(model.mbs, useSVD=True)
    return dict(out)
