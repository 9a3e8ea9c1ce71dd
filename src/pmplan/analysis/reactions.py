"""Joint reactions and the compatible deformation of the over-constraint (paper eqs. 35-44).

Rigid Newton-Euler over the seven bodies gives 42 equations in 44 unknowns: the
41 joint-constraint components (P: 5 each, U at A1, A2: 4, S at A3: 3, R at
B1, B2, B3: 5 each) and the 3 actuator forces. Limbs 1 and 2 both constrain the
platform's translation along u and its rotation about Y x u, so two constraints
are redundant: the rigid system has a two-dimensional null space. The paper's
compatibility conditions (42)-(43) close it: links 1 and 2 are cantilevers
clamped at A_i (length l3, axis z_i = (B_i - A_i)/l3, x_i = u, y_i = z_i x u),
loaded at the mass centre (distance a from A_i) by their own d'Alembert wrench
(F_c = m (g - a_c), M_c = -(I alpha + omega x I omega)) and at B_i by the platform
(-F_B, -M_B). With s = a, L = l3::

    EI delta_i = F_c.x s^2 (3L - s) / 6 + M_c.y s (2L - s) / 2 - F_B.x L^3 / 3 - M_B.y L^2 / 2
    GJ tau_i   = M_c.z s - M_B.z L

delta_i: deflection of B_i along u [m]; tau_i: twist about the link axis z_i [rad].
The conditions are delta_1 = delta_2 and tau_1 = tau_2.

Solved structurally, body by body (no 44 x 44 solve): each link's six equations
give its wrenches in terms of a few free components (link i = 1, 2: F_B.x, F_B.z
and the U-joint moment m_A; link 3: F_B.v and F_B.z, since the S joint carries no
moment); the platform's six equations and the two compatibility equations then
fix these eight numbers (one 8 x 8 linear solve, rows and columns scaled to
newtons); the sliders give the actuator forces and the P reactions explicitly.

Reaction contract (MODEL.md): for each joint of JOINT_NAMES the wrench (F, M),
base axes, M about the joint centre (P_i: slider i's mass centre; A_i, B_i:
those points), exerted by the proximal on the distal body (base -> slider ->
link -> platform). The actuator force f_i (along +Y for 1, 2, +X for 3, through
slider i's mass centre) is not part of P_i's reaction.

``rigid_system`` builds the full 42 x 44 system (plus the 2 compatibility rows)
in the paper's unknowns, for inspection and for the tests.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import casadi as ca
import numpy as np

from pmplan.model.dynamics import body_terms
from pmplan.model.kinematics import BODY_NAMES, closed_form_pose
from pmplan.model.params import RobotParams

__all__ = [
    "JOINT_NAMES",
    "JOINT_COMPONENTS",
    "Deformation",
    "ReactionFunctions",
    "Reactions",
    "deformation",
    "joint_reactions",
    "reaction_functions",
    "solve_reactions",
]

#: Ways to settle the two redundant constraints. "paper": eqs. (42)-(43), delta_1 = delta_2 and
#: tau_1 = tau_2; singular where those two differences do not depend on the redundant modes
#: (on the paper's trajectory (49) at t = 0.441 s, eta = (79.2 mm, 9.73 deg, 9.73 deg)).
#: "energy": Menabrea's theorem, dU*/d(mode) = 0 for both modes, never singular.
COMPATIBILITY = ("paper", "energy")
#: Joints in the paper's order of lambda (eq. 39).
JOINT_NAMES = ("P1", "A1", "B1", "P2", "A2", "B2", "P3", "A3", "B3")
#: Number of constraint components of each joint (41 in all).
JOINT_COMPONENTS = {"P1": 5, "A1": 4, "B1": 5, "P2": 5, "A2": 4, "B2": 5, "P3": 5, "A3": 3, "B3": 5}
#: Proximal and distal body of each joint (None: the base).
JOINT_BODIES = {
    "P1": (None, "slider1"),
    "A1": ("slider1", "link1"),
    "B1": ("link1", "platform"),
    "P2": (None, "slider2"),
    "A2": ("slider2", "link2"),
    "B2": ("link2", "platform"),
    "P3": (None, "slider3"),
    "A3": ("slider3", "link3"),
    "B3": ("link3", "platform"),
}
_X, _Y, _Z = (ca.DM([1.0, 0.0, 0.0]), ca.DM([0.0, 1.0, 0.0]), ca.DM([0.0, 0.0, 1.0]))
#: Rail direction of each slider (MODEL.md).
RAILS = (_Y, _Y, _X)


# ---------------------------------------------------------------- symbolic model
def _required_wrenches(terms: dict, eta_d: ca.SX, eta_dd: ca.SX, g: float) -> dict:
    """Per body: (m (a_c - g), I alpha + omega x I omega), the net joint and actuator
    wrench about the mass centre that its motion requires [N], [N m]."""
    grav = ca.DM([0.0, 0.0, -g])
    out = {}
    for name, b in terms.items():
        omega = b.J_w @ eta_d
        a = b.J_v @ eta_dd + b.a0
        alpha = b.J_w @ eta_dd + b.alpha0
        out[name] = (b.mass * (a - grav), b.inertia @ alpha + ca.cross(omega, b.inertia @ omega))
    return out


def _cantilever(params: RobotParams, frame: ca.SX, F_req, M_req, F_B, M_B) -> tuple:
    """(EI delta, GJ tau) of link 1 or 2: deflection of B along u times EI [N m^3] and
    twist about the link axis times GJ [N m^2] (module doc)."""
    L, s = params.geometry.l3, params.link12.com
    x, y, z = frame[:, 0], frame[:, 1], frame[:, 2]
    F_c, M_c = -F_req, -M_req
    EI_delta = (
        ca.dot(F_c, x) * s**2 * (3 * L - s) / 6
        + ca.dot(M_c, y) * s * (2 * L - s) / 2
        - ca.dot(F_B, x) * L**3 / 3
        - ca.dot(M_B, y) * L**2 / 2
    )
    GJ_tau = ca.dot(M_c, z) * s - ca.dot(M_B, z) * L
    return EI_delta, GJ_tau


def _complementary_energy(params: RobotParams, frame: ca.SX, F_req, M_req, F_B, M_B) -> ca.SX:
    """Complementary energy of link 1 or 2 in bending and torsion [J] (axial and shear
    strain neglected): U* = int_0^L (M_x^2 + M_y^2) / (2 EI) + M_z^2 / (2 GJ) dsigma, with
    M(sigma) the moment about the section at sigma of the loads beyond it (com and B).
    Exact by Simpson's rule: M is linear in sigma on [0, s) and [s, L]."""
    L, s = params.geometry.l3, params.link12.com
    st = params.stiffness
    EI, GJ = st.E * st.I_bend, st.G * st.J_torsion
    x, y, z = frame[:, 0], frame[:, 1], frame[:, 2]
    F_c, M_c, F_t, M_t = -F_req, -M_req, -F_B, -M_B

    def moment(sigma, with_com):
        m = M_t + (L - sigma) * ca.cross(z, F_t)
        if with_com:
            m += M_c + (s - sigma) * ca.cross(z, F_c)
        return m

    def density(m):
        return (ca.dot(m, x) ** 2 + ca.dot(m, y) ** 2) / (2 * EI) + ca.dot(m, z) ** 2 / (2 * GJ)

    U = 0
    for a, b, with_com in ((0.0, s, True), (s, L, False)):
        ends = [density(moment(a, with_com)), density(moment(b, with_com))]
        U += (b - a) / 6 * (ends[0] + 4 * density(moment((a + b) / 2, with_com)) + ends[1])
    return U


def redundant_modes(pose, params: RobotParams) -> ca.SX:
    """(8, 2) the two self-stress modes in the free components p of _limb_wrenches:
    a force along u, +t in limb 1 and -t in limb 2, with U-joint couples m_A1 = m_A2 =
    -(q1 - q2) t / 2 balancing the platform (mode 1), and a couple +k n_A in limb 1,
    -k n_A in limb 2 (mode 2)."""
    D_L = (pose.q[0] - pose.q[1]) / (2 * params.geometry.l3)
    z = ca.SX(0)
    return ca.horzcat(
        ca.vertcat(1, z, -D_L, -1, z, -D_L, z, z), ca.vertcat(z, z, 1, z, z, -1, z, z)
    )


def _limb_wrenches(pose, req: dict, params: RobotParams, p: ca.SX) -> dict:
    """Joint wrenches A_i, B_i (F, M about the joint centre) of the three links, affine
    in the free components p (8,): (F_B1.u, F_B1.z1, m_A1/l3, F_B2.u, F_B2.z2, m_A2/l3,
    F_B3.v, F_B3.z3) [N]; each link's six Newton-Euler equations hold for every p."""
    L, L4 = params.geometry.l3, params.geometry.l4
    u, v = pose.R[:, 0], pose.R[:, 1]
    n_A = ca.cross(_Y, u)  # U-joint moment axis, unit since u . Y = 0
    out = {}
    for i in (1, 2):
        frame = pose.frames[f"link{i}"]
        x, y, z = frame[:, 0], frame[:, 1], frame[:, 2]
        F_req, M_req = req[f"link{i}"]
        N_A = M_req + params.link12.com * ca.cross(z, F_req)  # required moment about A
        F_Bx, F_Bz, m_A = p[3 * i - 3], p[3 * i - 2], L * p[3 * i - 1]
        F_B = F_Bx * x + (ca.dot(N_A, x) / L) * y + F_Bz * z
        M_B = (m_A * ca.dot(n_A, y) - L * F_Bx - ca.dot(N_A, y)) * y
        M_B += (m_A * ca.dot(n_A, z) - ca.dot(N_A, z)) * z
        out[f"A{i}"] = (F_B + F_req, m_A * n_A)
        out[f"B{i}"] = (F_B, M_B)
    frame = pose.frames["link3"]
    x, z = frame[:, 0], frame[:, 2]
    F_req, M_req = req["link3"]
    N_A = M_req + params.link3.com * ca.cross(z, F_req)
    F_Bv, F_Bz = p[6], p[7]
    F_B = (-ca.dot(N_A, v) / L4) * x + F_Bv * v + F_Bz * z
    M_B = (L4 * F_Bv - ca.dot(N_A, x)) * x - ca.dot(N_A, z) * z
    out["A3"] = (F_B + F_req, ca.SX.zeros(3))
    out["B3"] = (F_B, M_B)
    return out


def reaction_expressions(
    params: RobotParams, eta: ca.SX, eta_d: ca.SX, eta_dd: ca.SX, compatibility: str = "paper"
) -> dict:
    """Symbolic joint reactions, actuator forces and compatible deformation.

    compatibility: "paper" (equal deflection along u and equal twist, eqs. 42-43) or
    "energy" (Menabrea: the complementary energy of links 1 and 2 stationary in the two
    redundant modes; see COMPATIBILITY).

    Returns {"W": (6, 9) wrenches in JOINT_NAMES order [N; N m], "f": (3,) [N],
    "deflection": (2,) [m], "twist": (2,) [rad] (links 1, 2), "compat_det": the determinant
    of the conditions' 2 x 2 sensitivity to the redundant modes [-] (0: reactions unbounded)},
    as SX of (eta, eta_d, eta_dd).
    """
    pose = closed_form_pose(eta, params)
    terms = body_terms(pose, eta, eta_d, params)
    req = _required_wrenches(terms, eta_d, eta_dd, params.g)
    L = params.geometry.l3
    p = ca.SX.sym("p", 8)
    limbs = _limb_wrenches(pose, req, params, p)

    # Platform Newton-Euler (6) and the compatibility conditions (2), linear in p.
    F_req, M_req = req["platform"]
    F_sum, M_sum = -F_req, -M_req
    for name in ("B1", "B2", "B3"):
        F_B, M_B = limbs[name]
        F_sum += F_B
        M_sum += M_B + ca.cross(pose.points[name] - pose.P, F_B)
    compat = [
        _cantilever(params, pose.frames[f"link{i}"], *req[f"link{i}"], *limbs[f"B{i}"])
        for i in (1, 2)
    ]
    if compatibility == "paper":
        conditions = ca.vertcat(
            (compat[0][0] - compat[1][0]) / L**3, (compat[0][1] - compat[1][1]) / L
        )
    elif compatibility == "energy":
        U = sum(
            _complementary_energy(
                params, pose.frames[f"link{i}"], *req[f"link{i}"], *limbs[f"B{i}"]
            )
            for i in (1, 2)
        )
        st = params.stiffness
        conditions = redundant_modes(pose, params).T @ ca.gradient(U, p) * (st.E * st.I_bend / L**3)
    else:
        raise ValueError(f"compatibility: expected one of {COMPATIBILITY}, got {compatibility!r}")
    residual = ca.vertcat(F_sum, M_sum / L, conditions)
    # Sensitivity of the two conditions to the two redundant modes (2 x 2, dimensionless):
    # its determinant vanishes where the compatibility conditions cannot fix the modes.
    mode_gain = ca.jacobian(conditions, p) @ redundant_modes(pose, params)
    compat_det = mode_gain[0, 0] * mode_gain[1, 1] - mode_gain[0, 1] * mode_gain[1, 0]
    K = ca.jacobian(residual, p)
    r = -ca.substitute(residual, p, ca.SX.zeros(8))
    p_sol = ca.solve(K, r)

    def at_solution(e):
        return ca.substitute(e, p, p_sol)

    W, f = {}, []
    for i in (1, 2, 3):
        F_A, M_A = limbs[f"A{i}"]
        F_s, M_s = req[f"slider{i}"]
        A, c_s = pose.points[f"A{i}"], pose.com[f"slider{i}"]
        F_tot = F_s + F_A  # P reaction + actuator force on the slider
        e = RAILS[i - 1]
        f_i = ca.dot(e, F_tot)
        f.append(f_i)
        W[f"P{i}"] = ca.vertcat(F_tot - f_i * e, M_s + M_A + ca.cross(A - c_s, F_A))
        W[f"A{i}"] = ca.vertcat(F_A, M_A)
        W[f"B{i}"] = ca.vertcat(*limbs[f"B{i}"])
    W_all = at_solution(ca.horzcat(*[W[n] for n in JOINT_NAMES]))
    f_all = at_solution(ca.vertcat(*f))
    s = params.stiffness
    EI, GJ = s.E * s.I_bend, s.G * s.J_torsion
    deflection = at_solution(ca.vertcat(compat[0][0], compat[1][0])) / EI
    twist = at_solution(ca.vertcat(compat[0][1], compat[1][1])) / GJ
    return {
        "W": W_all,
        "f": f_all,
        "deflection": deflection,
        "twist": twist,
        "compat_det": compat_det,
    }


def joint_bases(pose) -> dict[str, tuple[ca.SX, ca.SX]]:
    """Per joint: (centre (3,), basis (6, n_J)) with wrench = basis @ lambda_J, the
    constrained directions of the paper's eq. (35)-(38) (forces on top, moments below)."""
    u, v, w = pose.R[:, 0], pose.R[:, 1], pose.R[:, 2]
    n_A = ca.cross(_Y, u)
    E3 = ca.SX.eye(3)

    def basis(forces, moments):
        cols = [ca.vertcat(d, ca.SX.zeros(3)) for d in forces]
        cols += [ca.vertcat(ca.SX.zeros(3), d) for d in moments]
        return ca.horzcat(*cols)

    eye = [E3[:, k] for k in range(3)]
    out = {}
    for i in (1, 2, 3):
        perp = (_X, _Z) if i < 3 else (_Y, _Z)
        out[f"P{i}"] = (pose.com[f"slider{i}"], basis([ca.SX(d) for d in perp], eye))
    for i in (1, 2):
        out[f"A{i}"] = (pose.points[f"A{i}"], basis(eye, [n_A]))
        out[f"B{i}"] = (pose.points[f"B{i}"], basis(eye, [v, w]))
    out["A3"] = (pose.points["A3"], basis(eye, []))
    out["B3"] = (pose.points["B3"], basis(eye, [u, w]))
    return out


def rigid_system_expressions(params: RobotParams, eta, eta_d, eta_dd) -> dict:
    """The paper's system in its own unknowns x = (lambda (41) in JOINT_NAMES order, f (3)):

    A (42, 44) x = b (42,): each body's Newton-Euler equations (order of BODY_NAMES;
    rows: force [N], moment about the mass centre [N m]); C (2, 44) x = c (2,): the
    compatibility conditions EI (delta_1 - delta_2) [N m^3], GJ (tau_1 - tau_2) [N m^2].
    """
    pose = closed_form_pose(eta, params)
    terms = body_terms(pose, eta, eta_d, params)
    req = _required_wrenches(terms, eta_d, eta_dd, params.g)
    x = ca.SX.sym("x", 44)
    bases = joint_bases(pose)
    wrench, k = {}, 0
    for name in JOINT_NAMES:
        centre, B = bases[name]
        n = JOINT_COMPONENTS[name]
        wrench[name] = (centre, B @ x[k : k + n])
        k += n
    f = x[41:44]
    net = {b: [ca.SX.zeros(3), ca.SX.zeros(3)] for b in BODY_NAMES}
    for name in JOINT_NAMES:
        centre, Wj = wrench[name]
        for body, sign in zip(JOINT_BODIES[name], (-1.0, 1.0), strict=True):
            if body is None:
                continue
            net[body][0] += sign * Wj[:3]
            net[body][1] += sign * (Wj[3:] + ca.cross(centre - pose.com[body], Wj[:3]))
    for i in (1, 2, 3):
        net[f"slider{i}"][0] += f[i - 1] * RAILS[i - 1]
    res = ca.vertcat(
        *[ca.vertcat(net[b][0] - req[b][0], net[b][1] - req[b][1]) for b in BODY_NAMES]
    )
    compat = [
        _cantilever(
            params,
            pose.frames[f"link{i}"],
            *req[f"link{i}"],
            wrench[f"B{i}"][1][:3],
            wrench[f"B{i}"][1][3:],
        )
        for i in (1, 2)
    ]
    res_c = ca.vertcat(compat[0][0] - compat[1][0], compat[0][1] - compat[1][1])
    zero = ca.SX.zeros(44)
    return {
        "A": ca.jacobian(res, x),
        "b": -ca.substitute(res, x, zero),
        "C": ca.jacobian(res_c, x),
        "c": -ca.substitute(res_c, x, zero),
    }


# ---------------------------------------------------------------- CasADi Functions
@dataclass(frozen=True)
class ReactionFunctions:
    """CasADi Functions of (eta, eta_d, eta_dd) [m, rad; /s; /s^2], each (3,) (or (3, n)):

    reactions -> W (6, 9) joint wrenches in JOINT_NAMES order [N; N m], f (3,) [N],
        deflection (2,) [m], twist (2,) [rad] (links 1 and 2), compat_det [-];
    deformation -> deflection (2,) [m], twist (2,) [rad] (for the planner);
    rigid_system -> A (42, 44), b (42,), C (2, 44), c (2,) (see rigid_system_expressions).
    """

    reactions: ca.Function
    deformation: ca.Function
    rigid_system: ca.Function
    compatibility: str = "paper"


_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def build_reaction_functions(
    params: RobotParams, compatibility: str = "paper"
) -> ReactionFunctions:
    """Build the Functions of one parameter set (see ReactionFunctions, COMPATIBILITY)."""
    eta, eta_d, eta_dd = (ca.SX.sym(n, 3) for n in ("eta", "eta_d", "eta_dd"))
    names = ["eta", "eta_d", "eta_dd"]
    ex = reaction_expressions(params, eta, eta_d, eta_dd, compatibility)
    rs = rigid_system_expressions(params, eta, eta_d, eta_dd)
    args = [eta, eta_d, eta_dd]
    lean = ca.cse  # common subexpressions merged: about half the instructions
    return ReactionFunctions(
        reactions=ca.Function("reactions", args, lean(list(ex.values())), names, list(ex)),
        deformation=ca.Function(
            "deformation",
            args,
            lean([ex["deflection"], ex["twist"]]),
            names,
            ["deflection", "twist"],
        ),
        rigid_system=ca.Function("rigid_system", args, lean(list(rs.values())), names, list(rs)),
        compatibility=compatibility,
    )


def reaction_functions(robot, compatibility: str = "paper") -> ReactionFunctions:
    """The ReactionFunctions of a Robot, built once per robot and compatibility, cached."""
    if compatibility not in COMPATIBILITY:
        raise ValueError(f"compatibility: expected one of {COMPATIBILITY}, got {compatibility!r}")
    per_robot = _CACHE.setdefault(robot, {})
    if compatibility not in per_robot:
        per_robot[compatibility] = build_reaction_functions(robot.params, compatibility)
    return per_robot[compatibility]


# ---------------------------------------------------------------- Python API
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


def _states(eta, eta_d, eta_dd) -> tuple[list[np.ndarray], bool]:
    arrs = [np.asarray(a, dtype=float) for a in (eta, eta_d, eta_dd)]
    single = all(a.shape == (3,) for a in arrs)
    for a, n in zip(arrs, ("eta", "eta_d", "eta_dd"), strict=True):
        if not (a.shape == (3,) or (a.ndim == 2 and a.shape[1] == 3)):
            raise ValueError(f"{n}: expected shape (3,) or (n, 3), got {a.shape}")
    arrs = [np.atleast_2d(a) for a in arrs]
    n = max(a.shape[0] for a in arrs)
    return [np.broadcast_to(a, (n, 3)) for a in arrs], single


def solve_reactions(robot, eta, eta_d, eta_dd, compatibility: str = "paper") -> Reactions:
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
    robot, eta, eta_d, eta_dd, compatibility: str = "paper"
) -> dict[str, np.ndarray]:
    """Joint name (JOINT_NAMES) -> wrench (6,) or (n, 6): force [N] and moment about the
    joint centre [N m], base axes, exerted by the proximal on the distal body.

    eta [m, rad, rad], eta_d [m/s, rad/s], eta_dd [m/s^2, rad/s^2]: (3,) or (n, 3);
    compatibility: one of COMPATIBILITY.
    """
    return solve_reactions(robot, eta, eta_d, eta_dd, compatibility).wrenches


def deformation(robot, eta, eta_d, eta_dd, compatibility: str = "paper") -> Deformation:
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


def deformation_point_function(robot, compatibility: str = "paper") -> ca.Function:
    """For the planner: (eta, eta_d, eta_dd) -> delta (4,), compat_det.

    delta = (deflection of links 1, 2 along u / l3 [-], twist of links 1, 2 [rad]),
    so that both kinds weigh alike in deformation objectives; compat_det as in
    ReactionFunctions (the planner keeps it away from zero).
    """
    fns = reaction_functions(robot, compatibility)
    eta, eta_d, eta_dd = (ca.SX.sym(n, 3) for n in ("eta", "eta_d", "eta_dd"))
    out = fns.reactions(eta=eta, eta_d=eta_d, eta_dd=eta_dd)
    delta = ca.vertcat(out["deflection"] / robot.params.geometry.l3, out["twist"])
    return ca.Function(
        "deformation_point",
        [eta, eta_d, eta_dd],
        ca.cse([delta, out["compat_det"]]),
        ["eta", "eta_d", "eta_dd"],
        ["delta", "compat_det"],
    )
