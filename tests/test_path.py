"""GeometricPath: derivatives against finite differences, CasADi against numpy, C2 at knots."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from pmplan.motion.path import GeometricPath
from pmplan.motion.trajectory import PAPER_END, PAPER_START, paper_trajectory

FD_STEP = 1e-6
#: Central differences of a cubic with step 1e-6: truncation ~ h^2 |eta_sss|, rounding ~ eps/h.
FD_RTOL = 1e-6
FD_ATOL = 1e-8
#: CasADi and numpy evaluate the same polynomials: agreement to rounding.
SX_ATOL = 1e-12
#: Left and right limits at a knot differ by rounding only (C2).
KNOT_ATOL = 1e-9

WAYPOINTS = np.array(
    [
        [0.020, -0.17, -0.17],
        [0.040, -0.05, 0.02],
        [0.055, 0.08, -0.03],
        [0.070, 0.12, 0.10],
        [0.080, 0.17, 0.17],
    ]
)


def paths() -> dict[str, GeometricPath]:
    traj = paper_trajectory(201)
    return {
        "line": GeometricPath.line(PAPER_START, PAPER_END),
        "waypoints": GeometricPath.from_waypoints(WAYPOINTS),
        "trajectory_time": GeometricPath.from_trajectory(traj, by="time", pieces=20),
        "trajectory_arclength": GeometricPath.from_trajectory(traj, by="arclength", pieces=20),
    }


PATHS = paths()


@pytest.mark.parametrize("name", list(PATHS))
def test_derivatives_match_finite_differences(name):
    path = PATHS[name]
    s = np.random.default_rng(1).uniform(0.01, 0.99, 25)
    h = FD_STEP
    fd1 = (path.eta(s + h) - path.eta(s - h)) / (2 * h)
    fd2 = (path.eta_s(s + h) - path.eta_s(s - h)) / (2 * h)
    scale1 = np.abs(path.eta_s(s)).max()
    scale2 = max(np.abs(path.eta_ss(s)).max(), 1.0)
    np.testing.assert_allclose(
        path.eta_s(s), fd1, rtol=FD_RTOL, atol=FD_ATOL * scale1, err_msg=f"{name}: eta_s vs FD"
    )
    np.testing.assert_allclose(
        path.eta_ss(s), fd2, rtol=FD_RTOL, atol=FD_ATOL * scale2, err_msg=f"{name}: eta_ss vs FD"
    )


@pytest.mark.parametrize("name", list(PATHS))
@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_casadi_expression_and_its_derivatives_match_numpy(name, sym):
    path = PATHS[name]
    s = sym.sym("s")
    e = path.eta_sx(s)
    e_s = ca.jacobian(e, s)
    e_ss = ca.jacobian(e_s, s)
    fn = ca.Function("p", [s], [e, e_s, e_ss])
    for si in np.random.default_rng(2).uniform(0.0, 1.0, 15):
        out = [np.asarray(v).ravel() for v in fn(si)]
        for got, want, what in zip(
            out,
            (path.eta(si), path.eta_s(si), path.eta_ss(si)),
            ("eta", "eta_s", "eta_ss"),
            strict=True,
        ):
            np.testing.assert_allclose(
                got, want, atol=SX_ATOL, err_msg=f"{name} ({sym.__name__}): {what} at s={si}"
            )


@pytest.mark.parametrize("name", list(PATHS))
def test_path_is_c2_at_knots(name):
    path = PATHS[name]
    eps = 1e-11
    for k in path.knots[1:-1]:
        for order, f in enumerate((path.eta, path.eta_s, path.eta_ss)):
            scale = max(np.abs(f(path.knots)).max(), 1.0)
            np.testing.assert_allclose(
                f(k - eps),
                f(k + eps),
                atol=KNOT_ATOL * scale,
                err_msg=f"{name}: derivative {order} jumps at knot s={k}",
            )


def test_waypoint_spline_interpolates_and_has_natural_ends():
    path = GeometricPath.from_waypoints(WAYPOINTS)
    np.testing.assert_allclose(path.eta(path.knots), WAYPOINTS, atol=1e-14)
    np.testing.assert_allclose(path.eta_ss(np.array([0.0, 1.0])), 0.0, atol=1e-10)


def test_two_waypoints_give_the_line():
    a = GeometricPath.from_waypoints([PAPER_START, PAPER_END])
    b = GeometricPath.line(PAPER_START, PAPER_END)
    s = np.linspace(0, 1, 7)
    np.testing.assert_allclose(a.eta(s), b.eta(s), atol=1e-15)
    np.testing.assert_allclose(b.eta_ss(s), 0.0)


def test_trajectory_path_by_time_reproduces_the_trajectory():
    traj = paper_trajectory(101)
    path = GeometricPath.from_trajectory(traj, by="time", pieces=64)
    s = traj.t / traj.duration
    np.testing.assert_allclose(path.eta(s), traj.eta, atol=1e-6, err_msg="eta(t/T) vs eta(t)")
    np.testing.assert_allclose(
        path.eta_s(s) / traj.duration, traj.eta_d, atol=2e-4, err_msg="eta_s/T vs eta_d"
    )


def test_arclength_path_of_the_paper_quintic_is_the_straight_line():
    path = GeometricPath.from_trajectory(paper_trajectory(201), by="arclength")
    line = GeometricPath.line(PAPER_START, PAPER_END)
    s = np.linspace(0, 1, 101)
    np.testing.assert_allclose(path.eta(s), line.eta(s), atol=1e-7, err_msg="not the line")
    np.testing.assert_allclose(path.eta_s(s), line.eta_s(s), atol=1e-5, err_msg="not uniform")


def test_bad_waypoints_are_rejected():
    with pytest.raises(ValueError, match="coincide"):
        GeometricPath.from_waypoints([PAPER_START, PAPER_START, PAPER_END])
    with pytest.raises(ValueError, match="shape"):
        GeometricPath.from_waypoints([PAPER_START])
