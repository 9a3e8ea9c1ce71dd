"""The model of issue 2 against independent references.

Loop closure is written from docs/model.md (not from kinematics.py); Jacobians and
their time derivatives against central finite differences of the positions and
rotations; the power balance f . q_d = dE/dt; statics against finite differences
of the potential; the NOC forces against the independent Lagrange formulation
(pmplan.mechanisms.pur_psr.lagrange) and against the paper's block matrices of eq. (41).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from states import load_robot, random_poses, random_states

from pmplan import Robot, SingularPoseError, UnreachablePoseError
from pmplan.mechanisms.pur_psr.kinematics import BODY_NAMES, POINT_NAMES
from pmplan.mechanisms.pur_psr.lagrange import lagrange_inverse_dynamics
from pmplan.motion.trajectory import paper_trajectory, quintic

PRESETS = ("paper", "physical")

#: Loop-closure residuals [m] (and orthonormality, dimensionless).
TOL_CLOSURE = 1e-12
#: Finite-difference checks, relative to the scale of the compared quantity.
TOL_FD = 1e-6
#: Power balance f . q_d = dE/dt, relative to sum_i |f_i q_d_i|.
TOL_POWER = 1e-6
#: Power balance along (49), relative as TOL_POWER: measured 3.8e-10 (paper), 4.2e-10
#: (physical), docs/model.md's "3.8e-10".
TOL_POWER_49 = 1e-9
#: Two exact formulations of the same forces, relative to max |f|.
TOL_EXACT = 1e-9
#: NOC, stacked and Lagrange forces, relative to max |f|: measured 1.8e-16 to 3.2e-16
#: (8.5e-14 N along (49)), docs/model.md's "equal to round-off".
TOL_ROUNDOFF = 1e-13
#: Finite-difference steps: positions/rotations in eta [m or rad], time [s].
H_SPACE = 1e-4
H_TIME = 1e-4


@pytest.fixture(scope="module", params=PRESETS)
def robot(request) -> Robot:
    return load_robot(request.param)


@pytest.fixture(scope="module")
def paper() -> Robot:
    return load_robot("paper")


# ----------------------------------------------------------- helpers (docs/model.md)
def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def vee(S: np.ndarray) -> np.ndarray:
    """Axial vector of the skew part of S."""
    A = 0.5 * (S - S.T)
    return np.array([A[2, 1], A[0, 2], A[1, 0]])


def bodies(robot: Robot, eta: np.ndarray):
    """com (3, 7), frames (7, 3, 3), points (3, 6) at eta (3,)."""
    com, frames, points = (np.asarray(v) for v in robot.fn.bodies(eta))
    return com, np.stack([frames[:, 3 * k : 3 * k + 3] for k in range(7)]), points


def positions(robot: Robot, eta: np.ndarray) -> dict[str, np.ndarray]:
    """Every position-level quantity the Jacobians differentiate: P, q, com, rotations."""
    q, P, R = (np.asarray(v) for v in robot.fn.ik(eta)[:3])
    com, frames, _ = bodies(robot, eta)
    return {"P": P.ravel(), "q": q.ravel(), "R": R, "com": com, "frames": frames}


# ---------------------------------------------------------------- loop closure
def test_loop_closure_from_model_md(robot):
    g = robot.params.geometry
    r_s = np.asarray(robot.params.slider.com)
    for eta in random_poses(robot, 40, seed=1):
        pose = robot.inverse_kinematics(eta)
        z, th, ph = eta
        R = rot_y(th) @ rot_x(ph)  # psi = 0
        np.testing.assert_allclose(pose.rotation, R, atol=TOL_CLOSURE, err_msg="R_p != R_Y R_X")
        u, v = R[:, 0], R[:, 1]
        P = pose.position
        q1, q2, q3 = pose.q
        assert q1 > 0 > q2 and q3 > 0, f"assembly mode at {eta}: q = {pose.q}"
        A = {"A1": np.array([0, q1, 0]), "A2": np.array([0, q2, 0]), "A3": np.array([q3, 0, 0])}
        B = {"B1": P + g.l1 * v, "B2": P - g.l1 * v, "B3": P + g.l2 * u}
        for name, ref in {**A, **B}.items():
            np.testing.assert_allclose(
                pose.points[name], ref, atol=TOL_CLOSURE, err_msg=f"{name} at {eta}"
            )
        assert abs(P[2] - z) < TOL_CLOSURE
        assert abs(P[0] - z * math.tan(th)) < TOL_CLOSURE, "parasitic x != z tan(theta)"
        y_ref = math.tan(ph) * ((q3 - P[0]) * math.sin(th) - z * math.cos(th))
        assert abs(P[1] - y_ref) < TOL_CLOSURE, "parasitic y differs from docs/model.md"
        for i, length in ((1, g.l3), (2, g.l3), (3, g.l4)):
            d = A[f"A{i}"] - B[f"B{i}"]
            assert abs(np.linalg.norm(d) - length) < TOL_CLOSURE, f"|A{i}B{i}| at {eta}"
            axis = u if i < 3 else v
            assert abs(axis @ d) < TOL_CLOSURE, f"revolute axis not normal to link {i} at {eta}"
        # body frames: orthonormal, right-handed, along the links (docs/model.md)
        for name, Rb in pose.frames.items():
            np.testing.assert_allclose(Rb.T @ Rb, np.eye(3), atol=TOL_CLOSURE, err_msg=name)
            assert abs(np.linalg.det(Rb) - 1) < TOL_CLOSURE, f"{name} frame not right-handed"
        for i in (1, 2):
            Rb = pose.frames[f"link{i}"]
            zb = (B[f"B{i}"] - A[f"A{i}"]) / g.l3
            np.testing.assert_allclose(Rb[:, 2], zb, atol=TOL_CLOSURE, err_msg=f"link{i} z")
            np.testing.assert_allclose(Rb[:, 0], u, atol=TOL_CLOSURE, err_msg=f"link{i} x")
            np.testing.assert_allclose(Rb[:, 1], np.cross(zb, u), atol=TOL_CLOSURE)
            com = A[f"A{i}"] + robot.params.link12.com * zb
            np.testing.assert_allclose(pose.com[f"link{i}"], com, atol=TOL_CLOSURE)
        Rb = pose.frames["link3"]
        zb = (B["B3"] - A["A3"]) / g.l4
        np.testing.assert_allclose(Rb[:, 2], zb, atol=TOL_CLOSURE, err_msg="link3 z")
        np.testing.assert_allclose(Rb[:, 1], v, atol=TOL_CLOSURE, err_msg="link3 y")
        np.testing.assert_allclose(Rb[:, 0], np.cross(v, zb), atol=TOL_CLOSURE)
        np.testing.assert_allclose(pose.com["link3"], A["A3"] + robot.params.link3.com * zb)
        for i in (1, 2, 3):
            np.testing.assert_allclose(pose.frames[f"slider{i}"], np.eye(3), atol=0)
            np.testing.assert_allclose(pose.com[f"slider{i}"], A[f"A{i}"] + r_s, atol=1e-15)
        np.testing.assert_allclose(pose.frames["platform"], R, atol=TOL_CLOSURE)
        np.testing.assert_allclose(pose.com["platform"], P, atol=TOL_CLOSURE)
        assert np.all(pose.reach_margin > 0) and np.all(pose.root_args > 0)


# ---------------------------------------------------------------- Jacobians by FD
def _richardson(fd):
    """Richardson extrapolation of a central-difference estimator fd(h) -> dict: O(h^4)."""

    def wrapped(robot, *args, h=H_SPACE):
        a, b = fd(robot, *args, h=h), fd(robot, *args, h=h / 2)
        return {k: (4 * b[k] - a[k]) / 3 for k in a}

    return wrapped


@_richardson
def _fd_first(robot, eta, d, h=H_SPACE):
    """Central first derivatives along direction d of every position quantity."""
    p, m = positions(robot, eta + h * d), positions(robot, eta - h * d)
    c = positions(robot, eta)
    out = {k: (p[k] - m[k]) / (2 * h) for k in ("P", "q", "com")}
    out["omega_p"] = vee((p["R"] - m["R"]) / (2 * h) @ c["R"].T)
    out["omega"] = np.stack(
        [vee((p["frames"][k] - m["frames"][k]) / (2 * h) @ c["frames"][k].T) for k in range(7)]
    )
    return out


@_richardson
def _fd_mixed(robot, eta, a, b, h=H_SPACE):
    """d/ds_b of the first derivative along a: mixed central differences of positions,
    and of omega_a = vee(dR/ds_a R^T): d/ds_b = vee(d2R/ds_a ds_b R^T + dR/ds_a dR/ds_b^T)."""
    pp = positions(robot, eta + h * a + h * b)
    pm = positions(robot, eta + h * a - h * b)
    mp = positions(robot, eta - h * a + h * b)
    mm = positions(robot, eta - h * a - h * b)
    pa, ma = positions(robot, eta + h * a), positions(robot, eta - h * a)
    pb, mb = positions(robot, eta + h * b), positions(robot, eta - h * b)
    c = positions(robot, eta)

    def mixed(key):
        return (pp[key] - pm[key] - mp[key] + mm[key]) / (4 * h * h)

    def first(key, p_, m_):
        return (p_[key] - m_[key]) / (2 * h)

    out = {k: mixed(k) for k in ("P", "q")}

    def omega_d(R2, Ra, Rb, R):
        return vee(R2 @ R.T + Ra @ Rb.T)

    out["omega_p"] = omega_d(mixed("R"), first("R", pa, ma), first("R", pb, mb), c["R"])
    out["omega"] = np.stack(
        [
            omega_d(
                mixed("frames")[k],
                first("frames", pa, ma)[k],
                first("frames", pb, mb)[k],
                c["frames"][k],
            )
            for k in range(7)
        ]
    )
    return out


def _close(actual, desired, what, tol=TOL_FD):
    actual, desired = np.asarray(actual), np.asarray(desired)
    scale = max(np.abs(desired).max(), 1e-12)
    err = np.abs(actual - desired).max() / scale
    assert err < tol, f"{what}: relative error {err:.3g} > {tol:g}\n{actual}\nvs\n{desired}"


def test_maps_against_finite_differences(robot):
    eta_all, eta_d_all, _ = random_states(robot, 8, seed=2)
    links = [BODY_NAMES.index(n) for n in ("link1", "link2", "link3")]
    for eta, eta_d in zip(eta_all, eta_d_all, strict=True):
        km = robot.kinematic_maps(eta, eta_d)
        cols = [_fd_first(robot, eta, e) for e in np.eye(3)]
        K_p = np.column_stack([np.r_[c["P"], c["omega_p"]] for c in cols])
        _close(km.K_p, K_p, f"K_p at {eta}")
        _close(km.J_q, np.column_stack([c["q"] for c in cols]), f"J_q at {eta}")
        for i, k in enumerate(links):
            _close(km.J_w[i], np.column_stack([c["omega"][k] for c in cols]), f"J_w{i + 1}")
        # time derivatives along eta_d: d/dt (column j) = mixed derivative (e_j, eta_d)
        speed = np.linalg.norm(eta_d)
        mixed = [_fd_mixed(robot, eta, e, eta_d / speed) for e in np.eye(3)]
        mixed = [{k: speed * v for k, v in c.items()} for c in mixed]
        K_p_d = np.column_stack([np.r_[c["P"], c["omega_p"]] for c in mixed])
        _close(km.K_p_d, K_p_d, f"K_p_d at {eta}, {eta_d}")
        _close(km.J_q_d, np.column_stack([c["q"] for c in mixed]), f"J_q_d at {eta}")
        for i, k in enumerate(links):
            ref = np.column_stack([c["omega"][k] for c in mixed])
            _close(km.J_w_d[i], ref, f"J_w{i + 1}_d at {eta}, {eta_d}")
        assert abs(np.linalg.det(km.J_q) - robot.inverse_kinematics(eta).det_Jq) < 1e-12


def test_twists_against_finite_differences(robot):
    """Body twists t, t_d vs positions along eta(t) = eta + eta_d t + eta_dd t^2 / 2."""
    eta_all, eta_d_all, eta_dd_all = random_states(robot, 8, seed=3)
    h = H_SPACE / 3
    for eta, eta_d, eta_dd in zip(eta_all, eta_d_all, eta_dd_all, strict=True):
        t, t_d = (np.asarray(v) for v in robot.fn.twists(eta, eta_d, eta_dd))
        path = [bodies(robot, eta + eta_d * s + 0.5 * eta_dd * s * s) for s in (-h, 0.0, h)]
        (cm, Rm, _), (c0, R0, _), (cp, Rp, _) = path
        v_fd = (cp - cm) / (2 * h)
        a_fd = (cp - 2 * c0 + cm) / (h * h)
        w_fd = np.column_stack([vee((Rp[k] - Rm[k]) / (2 * h) @ R0[k].T) for k in range(7)])
        # alpha~ = skew part of R_dd R^T (R_d R_d^T is symmetric)
        al_fd = np.column_stack(
            [vee((Rp[k] - 2 * R0[k] + Rm[k]) / (h * h) @ R0[k].T) for k in range(7)]
        )
        _close(t[:3], v_fd, f"mass-centre velocities at {eta}")
        _close(t[3:], w_fd, f"angular velocities at {eta}")
        _close(t_d[:3], a_fd, f"mass-centre accelerations at {eta}", tol=1e-5)
        _close(t_d[3:], al_fd, f"angular accelerations at {eta}", tol=1e-5)


# ---------------------------------------------------------------- energy and power
def _energy(robot, eta: np.ndarray, eta_d: np.ndarray) -> np.ndarray:
    k, v = robot.fn.energy(eta.T, eta_d.T)
    return np.asarray(k).ravel() + np.asarray(v).ravel()


def _power_balance(robot, traj_at, t: np.ndarray, what: str, tol: float = TOL_POWER) -> float:
    """max relative |f . q_d - dE/dt| along traj_at(t) -> (eta, eta_d, eta_dd) (n, 3)."""
    eta, eta_d, eta_dd = traj_at(t)
    f = robot.actuation_forces(eta, eta_d, eta_dd)
    q_d = robot.actuator_velocities(eta, eta_d)

    def central(h):
        ep, edp, _ = traj_at(t + h)
        em, edm, _ = traj_at(t - h)
        return (_energy(robot, ep, edp) - _energy(robot, em, edm)) / (2 * h)

    dE = (4 * central(H_TIME / 2) - central(H_TIME)) / 3  # Richardson: O(h^4)
    power = np.sum(f * q_d, axis=1)
    scale = np.sum(np.abs(f * q_d), axis=1) + 1e-9
    err = np.abs(power - dE) / scale
    k = int(np.argmax(err))
    assert err[k] < tol, (
        f"{what}: f.q_d = {power[k]:.9g} W but dE/dt = {dE[k]:.9g} W at t = {t[k]:.4g} s"
    )
    return float(err.max())


def test_power_balance_paper_trajectory(robot):
    start, end, dur = paper_trajectory(2).eta[0], paper_trajectory(2).eta[-1], 0.5

    def at(t):
        tr = quintic(t, start, end, dur)
        return tr.eta, tr.eta_d, tr.eta_dd

    _power_balance(robot, at, np.linspace(0.005, 0.495, 99), "trajectory (49)", TOL_POWER_49)


def test_power_balance_random_smooth_trajectories(robot):
    rng = np.random.default_rng(4)
    ws = robot.params.workspace
    centre, half = ws.centre, 0.5 * (ws.upper - ws.lower)
    for trial in range(4):
        amp = 0.4 * half * rng.uniform(0.3, 1.0, (2, 3))
        w = rng.uniform(3.0, 15.0, (2, 3))
        ph = rng.uniform(0, 2 * np.pi, (2, 3))
        shift = rng.uniform(-0.3, 0.3, 3) * half

        def at(t, amp=amp, w=w, ph=ph, shift=shift):
            a = w[:, None, :] * t[None, :, None] + ph[:, None, :]
            amp_ = amp[:, None, :]
            w_ = w[:, None, :]
            eta = centre + shift + np.sum(amp_ * np.sin(a), axis=0)
            eta_d = np.sum(amp_ * w_ * np.cos(a), axis=0)
            eta_dd = -np.sum(amp_ * w_**2 * np.sin(a), axis=0)
            return eta, eta_d, eta_dd

        _power_balance(robot, at, np.linspace(0.0, 1.0, 60), f"random trajectory {trial}")


def test_statics_against_potential(robot):
    """At rest J_q^T f = dV/deta, V the potential energy, by central differences."""
    for eta in random_poses(robot, 10, seed=5):
        f = robot.static_forces(eta)
        dV = np.array(
            [
                (robot.energy(eta + H_SPACE * e, np.zeros(3))[1])
                - robot.energy(eta - H_SPACE * e, np.zeros(3))[1]
                for e in np.eye(3)
            ]
        ) / (2 * H_SPACE)
        J_q = robot.kinematic_maps(eta, np.zeros(3)).J_q
        _close(f, np.linalg.solve(J_q.T, dV), f"static forces at {eta}")


def test_kinetic_energy_from_twists(robot):
    """K = eta_d^T M_eta eta_d / 2 = sum of the bodies' kinetic energies from their twists."""
    eta_all, eta_d_all, _ = random_states(robot, 10, seed=6)
    masses = {"s": robot.params.slider, "l": robot.params.link12, "p": robot.params.platform}
    for eta, eta_d in zip(eta_all, eta_d_all, strict=True):
        t = np.asarray(robot.fn.twists(eta, eta_d, np.zeros(3))[0])
        _, frames, _ = bodies(robot, eta)
        K = 0.0
        for k, name in enumerate(BODY_NAMES):
            body = robot.params.link3 if name == "link3" else masses[name[0]]
            I = frames[k] @ np.diag(body.inertia) @ frames[k].T
            K += 0.5 * body.mass * t[:3, k] @ t[:3, k] + 0.5 * t[3:, k] @ I @ t[3:, k]
        _close(robot.energy(eta, eta_d)[0], K, f"kinetic energy at {eta}", tol=1e-12)


# ---------------------------------------------------------------- dynamics
def test_forward_inverse_identity(robot):
    eta, eta_d, eta_dd = random_states(robot, 50, seed=7)
    f = robot.actuation_forces(eta, eta_d, eta_dd)
    back = robot.forward_dynamics(eta, eta_d, f)
    _close(back, eta_dd, "forward(inverse(eta_dd)) != eta_dd", tol=1e-9)
    f2 = robot.actuation_forces(eta, eta_d, robot.forward_dynamics(eta, eta_d, f * 0.5))
    _close(f2, 0.5 * f, "inverse(forward(f)) != f", tol=1e-9)


def test_mass_matrix_spd_over_workspace(robot):
    ws = robot.params.workspace
    n = 6
    grid = np.stack(
        np.meshgrid(*[np.linspace(lo, hi, n) for lo, hi in zip(ws.lower, ws.upper, strict=True)]),
        axis=-1,
    ).reshape(-1, 3)
    M_all = np.asarray(robot.fn.mass_matrix(grid.T)).reshape(3, -1, 3).transpose(1, 0, 2)
    for eta, M in zip(grid, M_all, strict=True):
        assert np.all(np.isfinite(M)), f"M_eta not finite at {eta}"
        assert np.abs(M - M.T).max() <= 1e-14 * np.abs(M).max(), f"M_eta not symmetric at {eta}"
        ev = np.linalg.eigvalsh(M)
        assert ev.min() > 0, f"M_eta not positive definite at {eta}: eigenvalues {ev}"


@pytest.mark.parametrize("preset", PRESETS)
def test_noc_equals_lagrange(preset):
    robot = load_robot(preset)
    lag = lagrange_inverse_dynamics(robot.params)
    eta, eta_d, eta_dd = random_states(robot, 200, seed=8)
    f = robot.actuation_forces(eta, eta_d, eta_dd)
    f_lag = np.asarray(lag(eta.T, eta_d.T, eta_dd.T)).T
    _close(f, f_lag, f"{preset}: NOC forces != Lagrange forces", tol=TOL_ROUNDOFF)
    tr = paper_trajectory(101)
    f = robot.actuation_forces(tr.eta, tr.eta_d, tr.eta_dd)
    f_lag = np.asarray(lag(tr.eta.T, tr.eta_d.T, tr.eta_dd.T)).T
    _close(f, f_lag, f"{preset}: NOC != Lagrange along (49)", tol=TOL_ROUNDOFF)


def test_paper_block_matrices_eq41(robot):
    eta_all, eta_d_all, eta_dd_all = random_states(robot, 10, seed=9)
    for eta, eta_d, eta_dd in zip(eta_all, eta_d_all, eta_dd_all, strict=True):
        T, T_d, M, W, G, g, w_CS = (np.asarray(v) for v in robot.fn.noc(eta, eta_d))
        assert T.shape == (42, 3) and M.shape == (42, 42) and w_CS.shape == (42, 3)
        g = g.ravel()
        J_q = robot.kinematic_maps(eta, eta_d).J_q
        _close(T.T @ w_CS, J_q.T, f"T^T w_CS != J_q^T at {eta}", tol=1e-12)
        lhs = T.T @ M @ T @ eta_dd + T.T @ (M @ T_d + W @ T) @ eta_d - T.T @ G @ g
        f41 = np.linalg.solve(T.T @ w_CS, lhs)
        _close(f41, robot.actuation_forces(eta, eta_d, eta_dd), f"eq. (41) at {eta}", TOL_EXACT)
        # T and T_d are the twists' maps (body by body, (v, omega))
        t, t_d = (np.asarray(v) for v in robot.fn.twists(eta, eta_d, eta_dd))
        _close((T @ eta_d).reshape(7, 6).T, t, "T eta_d != twists", tol=1e-12)
        _close((T @ eta_dd + T_d @ eta_d).reshape(7, 6).T, t_d, "T_d != twist rates", 1e-12)
        _close(robot.mass_matrix(eta), T.T @ M @ T, "M_eta != T^T M T", tol=1e-12)


# ---------------------------------------------------------------- bad poses and batches
def test_unreachable_pose_raises_naming_the_pose(paper):
    for eta in ([0.2, 0.0, 0.0], [0.05, 1.2, 0.0], [0.05, 0.0, 1.3], [np.nan, 0.0, 0.0]):
        with pytest.raises(UnreachablePoseError) as info:
            paper.actuation_forces(np.array(eta), np.zeros(3), np.zeros(3))
        assert "pose eta = (z, theta, phi)" in str(info.value), str(info.value)
        if np.isfinite(eta[0]):
            assert f"{eta[0]:.6g} m" in str(info.value), str(info.value)
        with pytest.raises(UnreachablePoseError):
            paper.inverse_kinematics(np.array(eta))


def test_singular_pose_raises_naming_the_pose(paper):
    # links 1, 2 perpendicular to their rails (root argument 0), and a type-II
    # singularity inside the workspace box: det J_q = 0 at z = 0.02, theta = 0.175
    from scipy.optimize import brentq

    phi_s = brentq(
        lambda ph: float(paper.fn.ik(np.array([0.02, 0.175, ph]))[5]), 0.05, 0.125, xtol=1e-15
    )
    for eta in ([0.09, 0.0, 0.0], [0.02, 0.175, phi_s]):
        for call in (
            lambda e: paper.inverse_kinematics(e),
            lambda e: paper.actuation_forces(e, np.zeros(3), np.zeros(3)),
            lambda e: paper.forward_dynamics(e, np.zeros(3), np.zeros(3)),
            lambda e: paper.mass_matrix(e),
        ):
            with pytest.raises(SingularPoseError) as info:
                call(np.array(eta))
            assert f"{eta[1]:.6g} rad" in str(info.value), str(info.value)
    # a batch with one singular pose names that pose
    batch = np.array([[0.05, 0.0, 0.0], [0.09, 0.0, 0.0]])
    with pytest.raises(SingularPoseError, match=r"\(0\.09 m, 0 rad, 0 rad\)"):
        paper.actuation_forces(batch, np.zeros((2, 3)), np.zeros((2, 3)))


def test_batch_equals_single(robot):
    eta, eta_d, eta_dd = random_states(robot, 12, seed=10)
    fb = robot.actuation_forces(eta, eta_d, eta_dd)
    qdb = robot.actuator_velocities(eta, eta_d)
    ab = robot.forward_dynamics(eta, eta_d, fb)
    sb = robot.static_forces(eta)
    assert fb.shape == qdb.shape == ab.shape == sb.shape == (12, 3)
    for k in range(12):
        np.testing.assert_array_equal(fb[k], robot.actuation_forces(eta[k], eta_d[k], eta_dd[k]))
        np.testing.assert_array_equal(qdb[k], robot.actuator_velocities(eta[k], eta_d[k]))
        np.testing.assert_array_equal(ab[k], robot.forward_dynamics(eta[k], eta_d[k], fb[k]))
        np.testing.assert_array_equal(sb[k], robot.static_forces(eta[k]))
    # broadcasting a single pose against n rates
    f1 = robot.actuation_forces(eta[0], eta_d, eta_dd)
    np.testing.assert_array_equal(f1[3], robot.actuation_forces(eta[0], eta_d[3], eta_dd[3]))


def test_pose_fields_consistent(paper):
    eta = paper.params.workspace.centre
    pose = paper.inverse_kinematics(eta)
    assert set(pose.points) == set(POINT_NAMES) and set(pose.com) == set(BODY_NAMES)
    assert pose.x == pose.position[0] and pose.y == pose.position[1]
    for v in (pose.q, pose.position, pose.root_args, pose.reach_margin):
        assert np.all(np.isfinite(v))


@pytest.mark.parametrize("preset", PRESETS)
def test_stacked_inverse_dynamics_equals_noc(preset):
    """dynamics.stacked_inverse_dynamics (the leaner build) gives the same forces."""
    import casadi as ca

    from pmplan.mechanisms.pur_psr.dynamics import stacked_inverse_dynamics
    from pmplan.mechanisms.pur_psr.kinematics import closed_form_pose

    robot = load_robot(preset)
    e, ed, edd = (ca.SX.sym(n, 3) for n in ("eta", "eta_d", "eta_dd"))
    f = stacked_inverse_dynamics(closed_form_pose(e, robot.params), e, ed, edd, robot.params)
    fn = ca.Function("stacked", [e, ed, edd], [ca.cse(f)])
    eta, eta_d, eta_dd = random_states(robot, 100, seed=11)
    got = np.asarray(fn.map(100)(eta.T, eta_d.T, eta_dd.T)).T
    f_noc = robot.actuation_forces(eta, eta_d, eta_dd)
    _close(got, f_noc, f"{preset}: stacked != NOC", TOL_ROUNDOFF)
    lag = lagrange_inverse_dynamics(robot.params)
    f_lag = np.asarray(lag(eta.T, eta_d.T, eta_dd.T)).T
    _close(got, f_lag, f"{preset}: stacked != Lagrange", TOL_ROUNDOFF)
