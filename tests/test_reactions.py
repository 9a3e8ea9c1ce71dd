"""Joint reactions and compatible deformation (issue 3) against independent references.

Every body's Newton-Euler equations are rebuilt here in numpy, with body accelerations
from central finite differences of the body poses (robot.fn.bodies); the actuator forces
against the NOC closed form; the rigid system's rank from its singular values; the
cantilever formulas against Castigliano's theorem on the complementary energy; the
static solution against the mirror symmetry of the mechanism.
"""

from __future__ import annotations

import dataclasses
import warnings

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import null_space
from scipy.optimize import brentq
from states import load_robot
from states import random_states as shared_random_states

from pmplan import Robot
from pmplan.analysis.reactions import (
    COMPATIBILITY,
    JOINT_NAMES,
    deformation,
    joint_reactions,
    reaction_functions,
    solve_reactions,
)
from pmplan.cli import main
from pmplan.io.csvfile import read_csv
from pmplan.mechanisms.pur_psr.dynamics import body_inertias, body_terms
from pmplan.mechanisms.pur_psr.kinematics import closed_form_pose
from pmplan.mechanisms.pur_psr.params import PhysicalConsistencyWarning
from pmplan.mechanisms.pur_psr.reactions import (
    JOINT_BODIES,
    _cantilever,
    _complementary_energy,
    _required_wrenches,
)
from pmplan.motion.trajectory import paper_trajectory, quintic

PRESETS = ("paper", "physical")
N_STATES = 6
#: Newton-Euler residuals with FD accelerations (O(h^2) ~ 1e-8), relative to the largest
#: reaction force [N] (moments: times l3): measured 2.0e-8 (docs/reactions.md).
TOL_NE = 6e-8
#: The reactions' f against the NOC forces, relative: measured 1.7e-15 (docs/reactions.md).
TOL_F_NOC = 1e-13
#: Two exact computations of the same quantity (rounding only), relative.
TOL_EXACT = 1e-9
#: Time step of the finite differences along eta(t) = eta + eta_d t + eta_dd t^2 / 2 [s].
H_TIME = 1e-4
#: Relative singular-value threshold for the numerical rank.
RANK_RTOL = 1e-9
#: |compat_det| below which the paper's conditions are treated as near-singular.
DET_MIN = 2e-3
GRAV = np.array([0.0, 0.0, -9.81])
Y = np.array([0.0, 1.0, 0.0])
RAILS = {1: np.array([0.0, 1.0, 0.0]), 2: np.array([0.0, 1.0, 0.0]), 3: np.array([1.0, 0, 0])}


@pytest.fixture(scope="module", params=PRESETS)
def robot(request) -> Robot:
    return load_robot(request.param)


def random_states(robot: Robot, n: int, seed: int, det_min: float = DET_MIN):
    """(eta, eta_d, eta_dd), (n, 3) each, rates of the size of trajectory (49); poses
    clear of det J_q = 0 and of the paper conditions' singularity (|compat_det| > det_min)."""
    fns = reaction_functions(robot, "paper")
    eta, eta_d, eta_dd = shared_random_states(robot, 4 * n, seed)
    det = np.abs(np.asarray(fns.reactions(eta.T, eta_d.T, eta_dd.T)[4]).ravel())
    keep = np.flatnonzero(det >= det_min)[:n]
    assert keep.size == n, f"only {keep.size} of {4 * n} random states clear of the singularity"
    return eta[keep], eta_d[keep], eta_dd[keep]


def fd_body_motion(robot: Robot, eta, eta_d, eta_dd):
    """Per body (BODY_NAMES order): com acceleration (3,), omega (3,), alpha (3,) from
    central differences of robot.fn.bodies along eta(t) = eta + eta_d t + eta_dd t^2/2."""
    h = H_TIME
    ts = np.array([-2, -1, 0, 1, 2]) * h
    com, rot = [], []
    for t in ts:
        c, R, _ = (np.asarray(v) for v in robot.fn.bodies(eta + eta_d * t + 0.5 * eta_dd * t**2))
        com.append(c)
        rot.append(R.reshape(3, 7, 3).transpose(1, 0, 2))  # (7, 3, 3)

    def omega(k):  # angular velocity at ts[k] (k = 1, 2, 3), base axes
        S = np.einsum("bij,bkj->bik", (rot[k + 1] - rot[k - 1]) / (2 * h), rot[k])
        S = 0.5 * (S - S.transpose(0, 2, 1))
        return np.stack([S[:, 2, 1], S[:, 0, 2], S[:, 1, 0]], axis=1)

    acc = ((com[3] - 2 * com[2] + com[1]) / h**2).T  # (7, 3)
    return acc, omega(2), (omega(3) - omega(1)) / (2 * h), rot[2], com[2]


def newton_euler_residuals(robot: Robot, eta, eta_d, eta_dd, W: dict, f) -> np.ndarray:
    """(7, 6) residuals of each body's Newton-Euler equations with the reported wrenches."""
    acc, om, al, rot, com = fd_body_motion(robot, eta, eta_d, eta_dd)
    pose = robot.inverse_kinematics(eta)
    names = list(body_inertias(robot.params))
    centre = {f"P{i}": pose.com[f"slider{i}"] for i in (1, 2, 3)}
    centre.update({n: pose.points[n] for n in ("A1", "A2", "A3", "B1", "B2", "B3")})
    res = np.zeros((7, 6))
    for k, name in enumerate(names):
        m, I_body = body_inertias(robot.params)[name]
        I_base = rot[k] @ np.asarray(I_body) @ rot[k].T
        F = np.zeros(3)
        M = np.zeros(3)
        for joint, (prox, dist) in JOINT_BODIES.items():
            sign = 1.0 if dist == name else -1.0 if prox == name else 0.0
            if sign:
                Fj, Mj = W[joint][:3], W[joint][3:]
                F += sign * Fj
                M += sign * (Mj + np.cross(centre[joint] - com[:, k], Fj))
        if name.startswith("slider"):
            F += f[int(name[-1]) - 1] * RAILS[int(name[-1])]
        res[k, :3] = F - m * (acc[k] - GRAV)
        res[k, 3:] = M - (I_base @ al[k] + np.cross(om[k], I_base @ om[k]))
    return res


@pytest.mark.parametrize("compatibility", COMPATIBILITY)
def test_newton_euler_closes_with_fd_accelerations(robot, compatibility):
    eta, eta_d, eta_dd = random_states(robot, N_STATES, seed=1)
    L = robot.params.geometry.l3
    for k in range(N_STATES):
        R = solve_reactions(robot, eta[k], eta_d[k], eta_dd[k], compatibility)
        res = newton_euler_residuals(robot, eta[k], eta_d[k], eta_dd[k], R.wrenches, R.f)
        scale = max(np.abs(w[:3]).max() for w in R.wrenches.values())
        np.testing.assert_allclose(
            res / np.array([1, 1, 1, L, L, L]) / scale,
            0.0,
            atol=TOL_NE,
            err_msg=f"Newton-Euler of (body, component) does not close at state {k} "
            f"({compatibility}): rows in BODY_NAMES order",
        )


@pytest.mark.parametrize("compatibility", COMPATIBILITY)
def test_zero_along_free_joint_directions(robot, compatibility):
    eta, eta_d, eta_dd = random_states(robot, N_STATES, seed=2)
    for k in range(N_STATES):
        W = joint_reactions(robot, eta[k], eta_d[k], eta_dd[k], compatibility)
        pose = robot.inverse_kinematics(eta[k])
        u, v = pose.rotation[:, 0], pose.rotation[:, 1]
        scale = max(np.abs(w).max() for w in W.values())
        free = {
            "P1 force along rail": W["P1"][:3] @ RAILS[1],
            "P2 force along rail": W["P2"][:3] @ RAILS[2],
            "P3 force along rail": W["P3"][:3] @ RAILS[3],
            "A1 moment about Y": W["A1"][3:] @ Y,
            "A1 moment about u": W["A1"][3:] @ u,
            "A2 moment about Y": W["A2"][3:] @ Y,
            "A2 moment about u": W["A2"][3:] @ u,
            "A3 moment": np.abs(W["A3"][3:]).max(),
            "B1 moment about u": W["B1"][3:] @ u,
            "B2 moment about u": W["B2"][3:] @ u,
            "B3 moment about v": W["B3"][3:] @ v,
        }
        for what, value in free.items():
            assert abs(value) <= TOL_EXACT * scale, f"{what} = {value} at state {k}"


@pytest.mark.parametrize("compatibility", COMPATIBILITY)
def test_actuator_forces_equal_noc(robot, compatibility):
    eta, eta_d, eta_dd = random_states(robot, N_STATES, seed=3)
    tr = paper_trajectory(101)
    for e, ed, edd in ((eta, eta_d, eta_dd), (tr.eta, tr.eta_d, tr.eta_dd)):
        f = solve_reactions(robot, e, ed, edd, compatibility).f
        f_noc = robot.actuation_forces(e, ed, edd)
        np.testing.assert_allclose(
            f, f_noc, rtol=0, atol=TOL_F_NOC * np.abs(f_noc).max(), err_msg="f != NOC forces"
        )


def _lambda_from_wrenches(robot: Robot, eta, W: dict, f) -> np.ndarray:
    """The 44 unknowns of the paper's system (41 components, f) from the wrenches."""
    pose = robot.inverse_kinematics(eta)
    u, v, w = pose.rotation.T
    n_A = np.cross(Y, u)
    X, Z = np.eye(3)[0], np.eye(3)[2]
    parts = []
    for name in JOINT_NAMES:
        F, M = W[name][:3], W[name][3:]
        if name[0] == "P":
            perp = (X, Z) if name != "P3" else (Y, Z)
            parts.append([F @ perp[0], F @ perp[1], *M])
        elif name in ("A1", "A2"):
            parts.append([*F, M @ n_A])
        elif name == "A3":
            parts.append(list(F))
        else:
            axes = (v, w) if name != "B3" else (u, w)
            parts.append([*F, M @ axes[0], M @ axes[1]])
    return np.concatenate([np.concatenate(parts), f])


def _scaling(robot: Robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row scales (42,), compatibility row scales (2,) and unknown scales (44,) that make
    the paper's system dimensionless: moment rows / l3, moment unknowns * l3."""
    L = robot.params.geometry.l3
    row = np.tile(np.r_[np.ones(3), np.full(3, 1 / L)], 7)
    P, U, R = np.r_[0, 0, 1, 1, 1], np.r_[0, 0, 0, 1], np.r_[0, 0, 0, 1, 1]
    is_moment = np.concatenate([P, U, R, P, U, R, P, np.zeros(3), R, np.zeros(3)])
    return row, np.array([1 / L**3, 1 / L]), np.where(is_moment > 0, L, 1.0)


def test_rigid_system_rank_42_null_space_2_unique_with_compatibility(robot):
    eta, eta_d, eta_dd = random_states(robot, N_STATES, seed=4)
    fns = reaction_functions(robot, "paper")
    row, row_c, col = _scaling(robot)
    for k in range(N_STATES):
        A, b, C, c = (np.asarray(x) for x in fns.rigid_system(eta[k], eta_d[k], eta_dd[k]))
        As = row[:, None] * A * col[None, :]
        s = np.linalg.svd(As, compute_uv=False)
        rank = int(np.sum(s > RANK_RTOL * s[0]))
        assert A.shape == (42, 44) and rank == 42, f"rank {rank} of the rigid system, state {k}"
        assert 44 - rank == 2, "null space of the rigid system is not two-dimensional"
        Cs = row_c[:, None] * C * col[None, :]
        s_full = np.linalg.svd(np.vstack([As, Cs]), compute_uv=False)
        assert s_full[-1] > RANK_RTOL * s_full[0], f"rigid + compatibility singular at state {k}"
        x = col * np.linalg.solve(np.vstack([As, Cs]), np.r_[row * b.ravel(), row_c * c.ravel()])
        R = solve_reactions(robot, eta[k], eta_d[k], eta_dd[k], "paper")
        x_ours = _lambda_from_wrenches(robot, eta[k], R.wrenches, R.f)
        np.testing.assert_allclose(
            x_ours,
            x,
            rtol=0,
            atol=1e-7 * np.abs(x).max(),
            err_msg="structural elimination != solve of the paper's 44 x 44 system",
        )
        # the energy solution solves the same rigid system (it differs by a null vector)
        Re = solve_reactions(robot, eta[k], eta_d[k], eta_dd[k], "energy")
        xe = _lambda_from_wrenches(robot, eta[k], Re.wrenches, Re.f)
        np.testing.assert_allclose(
            A @ xe, b.ravel(), atol=TOL_EXACT * np.abs(A @ np.abs(xe)).max(), err_msg="energy"
        )


def test_paper_conditions_singular_on_trajectory_49():
    """The paper's conditions lose rank where compat_det = 0 (t ~ 0.441 s on (49)):
    the 44 x 44 system is singular there, the energy conditions are not."""
    robot = load_robot("paper")
    fns = reaction_functions(robot, "paper")
    tr = paper_trajectory(501)
    det = solve_reactions(robot, tr.eta, tr.eta_d, tr.eta_dd, "paper").compat_det
    k = np.flatnonzero(np.diff(np.sign(det)))
    assert len(k) == 1, f"expected one sign change of compat_det along (49), got {len(k)}"

    def det_at(t):
        s = quintic([t], tr.eta[0], tr.eta[-1], 0.5)
        return float(fns.reactions(s.eta[0], s.eta_d[0], s.eta_dd[0])[4])

    t0 = brentq(det_at, tr.t[k[0]], tr.t[k[0] + 1], xtol=1e-12)
    assert 0.43 < t0 < 0.45, f"singular time {t0}"
    s = quintic([t0], tr.eta[0], tr.eta[-1], 0.5)
    A, _, C, _ = (np.asarray(x) for x in fns.rigid_system(s.eta[0], s.eta_d[0], s.eta_dd[0]))
    row, row_c, col = _scaling(robot)
    S = np.vstack([row[:, None] * A, row_c[:, None] * C]) * col[None, :]
    sv = np.linalg.svd(S, compute_uv=False)
    assert sv[-1] < 1e-8 * sv[0], f"not singular at t = {t0}: rcond {sv[-1] / sv[0]}"
    e = solve_reactions(robot, tr.eta, tr.eta_d, tr.eta_dd, "energy")
    assert np.all(np.isfinite(e.deformation.deflection))
    assert np.all(np.abs(e.compat_det) > 1.0), "energy conditions near-singular"


@pytest.mark.parametrize("compatibility", COMPATIBILITY)
def test_scaling_stiffness_scales_deformation_not_reactions(robot, compatibility):
    k_scale = 3.7
    st = robot.params.stiffness
    stiff = dataclasses.replace(st, E=k_scale * st.E, G=k_scale * st.G)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        stiffer = Robot(robot.params.with_changes(stiffness=stiff))
    eta, eta_d, eta_dd = random_states(robot, N_STATES, seed=5)
    a = solve_reactions(robot, eta, eta_d, eta_dd, compatibility)
    b = solve_reactions(stiffer, eta, eta_d, eta_dd, compatibility)
    for name in JOINT_NAMES:
        np.testing.assert_allclose(
            b.wrenches[name],
            a.wrenches[name],
            rtol=0,
            atol=TOL_EXACT * np.abs(a.wrenches[name]).max(),
            err_msg=f"{name} changed with E, G",
        )
    np.testing.assert_allclose(b.deformation.deflection * k_scale, a.deformation.deflection, 1e-9)
    np.testing.assert_allclose(b.deformation.twist * k_scale, a.deformation.twist, rtol=1e-9)


def test_links_1_2_equal_deflection_and_twist(robot):
    """Deflection and twist recomputed here from the reported B reactions and FD body
    accelerations (cantilever formulas written out again); links 1 and 2 agree."""
    eta, eta_d, eta_dd = random_states(robot, N_STATES, seed=6)
    p = robot.params
    L, s = p.geometry.l3, p.link12.com
    EI, GJ = p.stiffness.E * p.stiffness.I_bend, p.stiffness.G * p.stiffness.J_torsion
    for k in range(N_STATES):
        R = solve_reactions(robot, eta[k], eta_d[k], eta_dd[k], "paper")
        acc, om, al, rot, _ = fd_body_motion(robot, eta[k], eta_d[k], eta_dd[k])
        defl, tw = [], []
        for i, body in ((1, 1), (2, 3)):  # link1, link2 in BODY_NAMES
            x, y, z = rot[body].T
            m, I_body = body_inertias(p)[f"link{i}"]
            I_base = rot[body] @ np.asarray(I_body) @ rot[body].T
            F_c = m * (GRAV - acc[body])
            M_c = -(I_base @ al[body] + np.cross(om[body], I_base @ om[body]))
            F_t, M_t = -R.wrenches[f"B{i}"][:3], -R.wrenches[f"B{i}"][3:]
            # a load P along x at distance a from the clamp: tip deflection P a^2 (3L - a) / 6EI;
            # a moment M about y at a: M a (2L - a) / 2EI; a torque T at a: twist T a / GJ.
            defl.append(
                (F_c @ x * s**2 * (3 * L - s) / 6 + M_c @ y * s * (2 * L - s) / 2)
                + (F_t @ x * L**3 / 3 + M_t @ y * L**2 / 2)
            )
            tw.append(M_c @ z * s + M_t @ z * L)
        defl, tw = np.array(defl) / EI, np.array(tw) / GJ
        np.testing.assert_allclose(R.deformation.deflection, defl, rtol=1e-6, atol=1e-12)
        np.testing.assert_allclose(R.deformation.twist, tw, rtol=1e-6, atol=1e-10)
        np.testing.assert_allclose(defl[0], defl[1], rtol=1e-6, err_msg="deflections differ")
        np.testing.assert_allclose(tw[0], tw[1], rtol=1e-6, err_msg="twists differ")
    d = deformation(robot, eta, eta_d, eta_dd)
    assert d.deflection.shape == (N_STATES, 2) and d.twist.shape == (N_STATES, 2)


def test_cantilever_formulas_follow_castigliano():
    """delta = dU*/d(tip force along u), tau = dU*/d(tip torque): the closed-form cantilever
    formulas against the complementary energy integrated by Simpson's rule."""
    params = load_robot("paper").params
    rng = np.random.default_rng(7)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    frame = ca.SX(Q * np.sign(np.linalg.det(Q)))
    F_req, M_req = ca.DM(rng.normal(size=3)), ca.DM(rng.normal(size=3) * 0.01)
    F_B, M_B = ca.SX.sym("F_B", 3), ca.SX.sym("M_B", 3)
    U = _complementary_energy(params, frame, F_req, M_req, F_B, M_B)
    EI_delta, GJ_tau = _cantilever(params, frame, F_req, M_req, F_B, M_B)
    st = params.stiffness
    x, z = frame[:, 0], frame[:, 2]
    # the tip load on the link is -F_B, -M_B
    dU_dFx = -ca.dot(ca.gradient(U, F_B), x)
    dU_dTz = -ca.dot(ca.gradient(U, M_B), z)
    fn = ca.Function("c", [F_B, M_B], [dU_dFx, EI_delta / (st.E * st.I_bend), dU_dTz])
    fn2 = ca.Function("d", [F_B, M_B], [GJ_tau / (st.G * st.J_torsion)])
    for _ in range(3):
        a, b = rng.normal(size=3) * 50, rng.normal(size=3)
        d_cast, d_formula, t_cast = (float(v) for v in fn(a, b))
        t_formula = float(fn2(a, b))
        assert abs(d_cast - d_formula) <= 1e-9 * abs(d_formula), (d_cast, d_formula)
        assert abs(t_cast - t_formula) <= 1e-9 * abs(t_formula), (t_cast, t_formula)


def test_static_mirror_symmetry():
    """At eta = (z, 0, 0) at rest the mechanism is symmetric under Y -> -Y: limb 2's
    wrenches mirror limb 1's (forces as vectors, moments as pseudo-vectors), the twists
    are opposite, and the paper's (equal) twists therefore vanish."""
    robot = load_robot("physical")
    Mirror = np.diag([1.0, -1.0, 1.0])
    for compatibility in COMPATIBILITY:
        R = solve_reactions(robot, [0.05, 0.0, 0.0], np.zeros(3), np.zeros(3), compatibility)
        for a, b in (("A1", "A2"), ("B1", "B2"), ("P1", "P2")):
            Fa, Ma = R.wrenches[a][:3], R.wrenches[a][3:]
            Fb, Mb = R.wrenches[b][:3], R.wrenches[b][3:]
            np.testing.assert_allclose(Fb, Mirror @ Fa, atol=1e-9 * np.abs(Fa).max())
            np.testing.assert_allclose(Mb, -Mirror @ Ma, atol=1e-9 * np.abs(Fa).max())
        d = R.deformation
        # twists are pseudo-scalars under the mirror, deflections along u are not
        np.testing.assert_allclose(d.twist[1], -d.twist[0], rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(d.deflection[1], d.deflection[0], rtol=1e-9)
        if compatibility == "paper":
            np.testing.assert_allclose(d.twist, 0.0, atol=1e-15, err_msg="paper: twist != 0")


def test_cli_reactions_writes_csv_plots_and_warns_of_the_singularity(tmp_path, capsys):
    out = tmp_path / "rx"
    assert (
        main(["reactions", "--compatibility", "paper", "--samples", "41", "--out", str(out)]) == 0
    )
    err = capsys.readouterr().err
    assert "singular at t = 0.44" in err, err
    cols = read_csv(out / "reactions.csv")
    for name in ("f1", "B1_Fx", "A3_Mz", "deflection2", "twist1", "compat_det"):
        assert name in cols and len(cols[name]) == 41, name
    assert (out / "reactions.png").stat().st_size > 0
    assert (out / "deformation.png").stat().st_size > 0
    assert main(["reactions", "--samples", "11", "--out", str(out)]) == 2, (
        "overwrote without --force"
    )


def test_energy_solution_minimizes_complementary_energy(robot):
    """Menabrea: among all solutions of the rigid system (the energy solution plus the
    numerical null space of the 42 x 44 matrix, independent of the analytic modes used
    in the solve), the energy solution has the least complementary energy of links 1, 2."""
    p = robot.params
    e, ed, edd = (ca.SX.sym(n, 3) for n in ("eta", "eta_d", "eta_dd"))
    WB = ca.SX.sym("WB", 6, 2)
    pose = closed_form_pose(e, p)
    req = _required_wrenches(body_terms(pose, e, ed, p), ed, edd, p.g)
    U = sum(
        _complementary_energy(
            p, pose.frames[f"link{i}"], *req[f"link{i}"], WB[:3, i - 1], WB[3:, i - 1]
        )
        for i in (1, 2)
    )
    U_fn = ca.Function("U", [e, ed, edd, WB], [U])
    fns = reaction_functions(robot, "energy")
    eta, eta_d, eta_dd = random_states(robot, 3, seed=8, det_min=0.0)
    row, _, col = _scaling(robot)
    b1, b2 = slice(9, 14), slice(23, 28)  # lambda_B1, lambda_B2 in the 44 unknowns
    rng = np.random.default_rng(9)
    for k in range(3):
        A = np.asarray(fns.rigid_system(eta[k], eta_d[k], eta_dd[k])[0])
        N = col[:, None] * null_space(row[:, None] * A * col[None, :])
        assert N.shape[1] == 2
        R = solve_reactions(robot, eta[k], eta_d[k], eta_dd[k], "energy")
        x = _lambda_from_wrenches(robot, eta[k], R.wrenches, R.f)
        pose = robot.inverse_kinematics(eta[k])
        _, v, w = pose.rotation.T

        def energy(xx, k=k, v=v, w=w):
            W = np.column_stack([np.r_[xx[s][:3], xx[s][3] * v + xx[s][4] * w] for s in (b1, b2)])
            return float(U_fn(eta[k], eta_d[k], eta_dd[k], W))

        U0 = energy(x)
        scale = np.abs(x[b1]).max()
        for _ in range(4):
            n = N @ rng.normal(size=2)
            n *= 1e-3 * scale / np.abs(n).max()
            up, down = energy(x + n), energy(x - n)
            assert up > U0 and down > U0, f"not a minimum at state {k}: {down}, {U0}, {up}"
            # stationary: the first-order change is negligible against the second-order one
            assert abs(up - down) < 1e-6 * (up + down - 2 * U0) + 1e-30, (
                up - down,
                up + down - 2 * U0,
            )


def test_bad_pose_and_shapes_raise():
    from pmplan import UnreachablePoseError

    robot = load_robot("paper")
    z = np.zeros(3)
    with pytest.raises(UnreachablePoseError, match="unreachable"):
        joint_reactions(robot, [0.2, 0.0, 0.0], z, z)
    with pytest.raises(ValueError, match="eta_d"):
        deformation(robot, [0.05, 0.0, 0.0], np.zeros(4), z)
    with pytest.raises(ValueError, match="compatibility"):
        reaction_functions(robot, "exact")


def test_functions_differentiate_for_the_planner():
    """The planner's use: MX calls and their jacobians; d(deflection)/d(eta_dd) against
    central differences."""
    robot = load_robot("paper")
    fn = reaction_functions(robot, "energy").deformation
    e, ed, edd = (ca.MX.sym(n, 3) for n in ("eta", "eta_d", "eta_dd"))
    J = ca.Function("J", [e, ed, edd], [ca.jacobian(fn(e, ed, edd)[0], edd)])
    x = (np.array([0.05, 0.05, -0.08]), np.array([0.1, 0.5, -0.3]), np.array([1.0, 4.0, -2.0]))
    h = 1e-3
    fd = np.column_stack(
        [
            (
                np.asarray(fn(x[0], x[1], x[2] + h * d)[0])
                - np.asarray(fn(x[0], x[1], x[2] - h * d)[0])
            ).ravel()
            / (2 * h)
            for d in np.eye(3)
        ]
    )
    np.testing.assert_allclose(np.asarray(J(*x)), fd, rtol=1e-6, atol=1e-15)


def _stated(value: float, stated: str, what: str) -> None:
    """value within one unit of the last digit of the figure as docs/reactions.md writes it
    ("0.0385": within 1e-4; "3.4e-2": within 0.1e-2)."""
    mantissa, _, exponent = stated.partition("e")
    digits = len(mantissa.split(".")[1]) if "." in mantissa else 0
    unit = 10.0 ** (-digits + (int(exponent) if exponent else 0))
    assert abs(value - float(stated)) <= unit, f"{what}: recomputed {value:.6g}, stated {stated}"


def test_reactions_md_figures():
    """docs/reactions.md's figures along (49) at 501 samples (2001 for the pole's growth):
    the singular time and pose of the paper's conditions, the Fig. 4/5 table (both forms,
    t < 0.40 s and the whole of (49)), the physical preset's deformation, compat_det of the
    energy form, the conditioning of the rigid system at random states, EI and GJ, and the
    section that would match the paper's peaks."""
    mm, mrad, deg = 1e3, 1e3, 180.0 / np.pi

    def peaks(robot: Robot, samples: int, form: str, t_max: float = np.inf) -> dict:
        tr = paper_trajectory(samples)
        R = solve_reactions(robot, tr.eta, tr.eta_d, tr.eta_dd, form)
        k = tr.t < t_max
        W = {j: np.asarray(w)[k] for j, w in R.wrenches.items()}
        return {
            "deflection": np.abs(R.deformation.deflection[k]).max(axis=0) * mm,
            "twist": np.abs(R.deformation.twist[k]).max(axis=0) * mrad,
            "F": {j: float(np.linalg.norm(w[:, :3], axis=1).max()) for j, w in W.items()},
            "M": {j: float(np.linalg.norm(w[:, 3:], axis=1).max()) for j, w in W.items()},
            "det": R.compat_det[k],
            "f": np.abs(R.f[k]).max(axis=0),
        }

    paper, physical = load_robot("paper"), load_robot("physical")
    # the singular time of the paper's conditions, both presets
    for robot in (paper, physical):
        fns = reaction_functions(robot, "paper")
        tr = paper_trajectory(501)

        def det_at(t: float, fns=fns, tr=tr) -> float:
            s = quintic([t], tr.eta[0], tr.eta[-1], 0.5)
            return float(fns.reactions(s.eta[0], s.eta_d[0], s.eta_dd[0])[4])

        t0 = brentq(det_at, 0.43, 0.45, xtol=1e-12)
        _stated(t0, "0.4415", f"{robot.params.name}: singular time [s]")
        eta = quintic([t0], tr.eta[0], tr.eta[-1], 0.5).eta[0]
        _stated(eta[0] * mm, "79.2", "z there [mm]")
        _stated(eta[1] * deg, "9.73", "theta there [deg]")
        _stated(eta[2] * deg, "9.73", "phi there [deg]")
    table = {  # (form, t_max): deflection 1/2 [mm], twist 1/2 [mrad], |F| A1, B1 [N],
        # |M| A1, B1, B3 [N m]
        ("paper", 0.40): (("0.0385", "0.0385"), ("2.36", "2.36"), "280", ("1.75", "4.41", "6.26")),
        ("paper", np.inf): (("2.17", "2.17"), ("400", "400"), "1846", ("119", "171", "6.26")),
        ("energy", np.inf): (
            ("0.0525", "0.0259"),
            ("1.54", "0.53"),
            "281",
            ("2.55", "3.74", "6.26"),
        ),
    }
    for (form, t_max), (deflection, twist, force, moments) in table.items():
        p = peaks(paper, 501, form, t_max)
        what = f"{form}, t < {t_max} s"
        for i in range(2):
            _stated(float(p["deflection"][i]), deflection[i], f"{what}: deflection {i + 1} [mm]")
            if twist[i] == "400":  # "0.40 rad"
                _stated(float(p["twist"][i]) / mrad, "0.40", f"{what}: twist {i + 1} [rad]")
            else:
                _stated(float(p["twist"][i]), twist[i], f"{what}: twist {i + 1} [mrad]")
        for joint in ("A1", "B1"):
            _stated(p["F"][joint], force, f"{what}: max |F| at {joint} [N]")
        for joint, stated in zip(("A1", "B1", "B3"), moments, strict=True):
            _stated(p["M"][joint], stated, f"{what}: max |M| at {joint} [N m]")
        if t_max < np.inf or form == "energy":  # B3 carries the largest moment
            assert max(p["M"], key=p["M"].get) == "B3", f"{what}: largest moment off B3"
        for i, stated in enumerate(("268", "199", "27")):
            _stated(float(p["f"][i]), stated, f"{what}: peak f{i + 1} [N]")
        if form == "energy":
            assert 3.2 <= p["det"].min() and p["det"].max() <= 4.0, "energy compat_det range"
            _stated(float(p["deflection"][0] / p["deflection"][1]), "2", "deflection ratio")
    pole = peaks(paper, 2001, "paper")
    _stated(pole["F"]["B1"] / 1e6, "2.2", "max |F_B1| with 2001 samples [MN]")
    for form, deflection, twist in (("paper", "0.0367", "3.11"), ("energy", "0.0522", "1.58")):
        p = peaks(physical, 501, form, 0.40 if form == "paper" else np.inf)
        _stated(float(p["deflection"][0]), deflection, f"physical, {form}: deflection [mm]")
        _stated(float(p["twist"][0]), twist, f"physical, {form}: twist [mrad]")
    # the rigid system's and the closed system's conditioning at random states
    for robot in (paper, physical):
        eta, eta_d, eta_dd = random_states(robot, N_STATES, seed=4)
        fns = reaction_functions(robot, "paper")
        row, row_c, col = _scaling(robot)
        rigid, closed = [], []
        for k in range(N_STATES):
            A, _, C, _ = (np.asarray(x) for x in fns.rigid_system(eta[k], eta_d[k], eta_dd[k]))
            As, Cs = row[:, None] * A * col[None, :], row_c[:, None] * C * col[None, :]
            s = np.linalg.svd(As, compute_uv=False)
            s_full = np.linalg.svd(np.vstack([As, Cs]), compute_uv=False)
            rigid.append(s[-1] / s[0])
            closed.append(s_full[-1] / s_full[0])
        _stated(min(rigid), "3.4e-2", "smallest rcond of the scaled rigid system")
        _stated(min(closed), "9.0e-3", "smallest rcond of the scaled 44 x 44 system")
    # the section: EI, GJ; the torsion-to-bending ratio; the section matching the paper
    st = paper.params.stiffness
    EI, GJ = st.E * st.I_bend, st.G * st.J_torsion
    _stated(EI, "33.9", "EI [N m^2]")
    _stated(GJ, "25.5", "GJ [N m^2]")
    p = peaks(paper, 501, "paper", 0.40)
    deflection, twist = float(p["deflection"][0]) / mm, float(p["twist"][0]) / mrad
    _stated(twist / deflection, "61", "twist / deflection [rad/m]")
    _stated(0.01 / 0.0148e-3, "676", "the paper's twist / deflection [rad/m]")
    _stated(0.01 / twist, "4", "the paper's twist over pmplan's")
    _stated(EI * deflection / 0.0148e-3, "88", "EI matching the paper's deflection [N m^2]")
    _stated(GJ * twist / 0.01, "6", "GJ matching the paper's twist [N m^2]")
