"""The figures of README.md's validation table (and docs/validation.md) that no other test
recomputes, each to its last stated digit.

The model's side is computed from the model along the paper's trajectory (49), the
planner's by solving the shipped problem files as shipped; the paper's own values
(≈ 250 / 190 / 60 N, read off its text) are quoted, not computed. A figure is held when
the recomputed value lies within one unit of the stated figure's last digit
("267.9" N: within 0.1 N; "17198" N² s: within 1 N² s).
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq
from test_retime import phase_plane_duration

import pmplan
from pmplan.mechanisms import PhysicalConsistencyWarning
from pmplan.motion.trajectory import paper_trajectory
from pmplan.retiming import retime

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
#: Samples of (49) over its 0.5 s (the peaks' times are resolved to 0.25 ms).
SAMPLES = 2001
#: The stated figures [N]: peak |f_i| along (49), |f_i| at rest at its start pose, and the
#: peak of the dynamic part |f_i - f_i,static(eta)| (paper preset).
PEAK = ("267.9", "199.1", "27.2")
STATIC_AT_START = ("247.6", "184.2", "25.9")
DYNAMIC_PART = ("31.8", "22.2", "4.6")
#: ∫ fᵀf dt of the quintic (49) [N² s].
QUINTIC_FORCE_L2 = "17858"
#: toppra's minimum time along the line of (49) at |f_i| <= 300 N, 1000 gridpoints [ms].
TOPPRA_DURATION_MS = "157.80"
#: The same optimum by phase-plane integration (test_retime's, not toppra, no grid) [ms].
PHASE_PLANE_DURATION_MS = "157.48"
#: The force limit of paper_path_time_optimal.toml [N].
F_MAX = 300.0
#: Seconds to milliseconds.
MS = 1e3
#: docs/model.md, "Peak actuation forces along (49)": the time of each peak [s], the
#: signed static force at t = 0 [N], the peaks on the physical preset [N].
PEAK_TIME = ("0.048", "0.052", "0.028")
STATIC_SIGNED = ("-247.6", "184.2", "-25.9")
PEAK_PHYSICAL = ("273.1", "200.8", "26.3")
#: The physical preset's peaks less the paper preset's [N].
PHYSICAL_MINUS_PAPER = ("5.1", "1.7", "-0.9")
#: Its account of the difference: peaks with massless links and sliders, with g = 0, and
#: along (49) with the sign of phi reversed [N]; with theta reversed (49) crosses the
#: type-II singular surface, forces above this [N] at SAMPLES samples.
PEAK_MASSLESS_LINKS = ("264", "196", "26")
PEAK_NO_GRAVITY = ("32", "22", "4.6")
PEAK_PHI_REVERSED = ("199", "268", "27")
THETA_REVERSED_ABOVE = 1e5
#: The paper's peaks read off its Fig. 4 [N] (references, not pmplan's) and the stated
#: relative differences [%] of pmplan's peaks and static forces to them (limbs 1, 2).
PAPER_PEAK = (250.0, 190.0, 60.0)
PEAK_ABOVE_PAPER_PCT = ("7", "5")
STATIC_FROM_PAPER_PCT = ("1", "3")
LIMB3_FACTOR = "2.2"
#: det J_q = 0 at z = 20 mm, theta = 0.175 rad, phi = +-this [rad] (docs/model.md).
SINGULAR_PHI = "0.1241"


def _holds(value: float, stated: str, what: str) -> None:
    """value lies within one unit of the last digit of stated, a figure as written
    ("267.9": within 0.1; "157.80": within 0.01)."""
    decimals = len(stated.split(".")[1]) if "." in stated else 0
    unit = 10.0**-decimals
    assert abs(value - float(stated)) <= unit, (
        f"{what}: recomputed {value:.6g}, stated {stated} (more than {unit:g} apart)"
    )


@pytest.fixture(scope="module")
def paper() -> pmplan.Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        return pmplan.Robot.preset("paper")


def _solved(name: str) -> pmplan.Result:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        result = pmplan.solve(pmplan.load_problem(PROBLEMS / f"{name}.toml"))
    assert result.success and result.verification.passed, f"{name}: {result.status}"
    return result


def test_forces_along_49_are_the_stated_figures(paper: pmplan.Robot) -> None:
    tr = paper_trajectory(SAMPLES)
    f = paper.actuation_forces(tr.eta, tr.eta_d, tr.eta_dd)
    rest = np.zeros_like(tr.eta)
    f_static = paper.actuation_forces(tr.eta, rest, rest)
    for i in range(paper.mechanism.m):
        _holds(float(np.abs(f[:, i]).max()), PEAK[i], f"peak |f{i + 1}| along (49) [N]")
        _holds(float(abs(f_static[0, i])), STATIC_AT_START[i], f"static |f{i + 1}| at t = 0 [N]")
        dynamic = float(np.abs(f[:, i] - f_static[:, i]).max())
        _holds(dynamic, DYNAMIC_PART[i], f"peak dynamic part of f{i + 1} [N]")
    l2 = float(np.trapezoid(np.sum(f**2, axis=1), tr.t))
    _holds(l2, QUINTIC_FORCE_L2, "∫ fᵀf dt of the quintic (49) [N² s]")


def test_minimum_time_along_the_line_of_49() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        problem = pmplan.load_problem(PROBLEMS / "paper_path_time_optimal.toml")
    assert problem.path is not None
    r = retime(problem.robot, problem.path, problem.limits, 1000)
    _holds(MS * r.duration, TOPPRA_DURATION_MS, "toppra's duration at 1000 gridpoints [ms]")
    assert problem.limits.f_max is not None and np.all(problem.limits.f_max == F_MAX)
    optimum = phase_plane_duration(problem.robot, problem.path, F_MAX)
    _holds(MS * optimum, PHASE_PLANE_DURATION_MS, "the phase-plane optimum [ms]")


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "figure", "stated"),
    [
        ("paper_min_force", "force_l2", "17198"),
        ("paper_min_force", "peak", "265"),
        ("paper_min_time", "duration", "0.157"),
        ("paper_path_time_optimal", "duration", "0.1607"),
    ],
)
def test_shipped_problems_give_the_stated_optima(name: str, figure: str, stated: str) -> None:
    """The shipped files as shipped (20 intervals; the path problem 50): ∫ fᵀf dt [N² s],
    the peak max_i |f_i| [N], the duration [s]."""
    result = _solved(name)
    value = {
        "force_l2": result.force_l2,
        "peak": float(np.max(result.peak_forces)),
        "duration": result.duration,
    }[figure]
    _holds(float(value), stated, f"{name}: {figure}")


def test_model_md_force_table_and_account(paper: pmplan.Robot) -> None:
    """docs/model.md's table of peaks along (49) beyond README's (the peaks' times, the
    static forces' signs, the physical preset) and the figures of its account of the
    difference to the paper: massless links and sliders, g = 0, phi and theta reversed."""
    tr = paper_trajectory(SAMPLES)
    f = paper.actuation_forces(tr.eta, tr.eta_d, tr.eta_dd)
    rest = np.zeros(tr.eta.shape[1])
    f_static = paper.actuation_forces(tr.eta[0], rest, rest)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        physical = pmplan.Robot.preset("physical")
    f_physical = physical.actuation_forces(tr.eta, tr.eta_d, tr.eta_dd)
    p = paper.params
    massless = {
        body: replace(getattr(p, body), mass=0.0, inertia=(0.0, 0.0, 0.0))
        for body in ("slider", "link12", "link3")
    }
    f_massless = pmplan.Robot(p.with_changes(**massless)).actuation_forces(
        tr.eta, tr.eta_d, tr.eta_dd
    )
    f_no_gravity = pmplan.Robot(p.with_changes(g=0.0)).actuation_forces(tr.eta, tr.eta_d, tr.eta_dd)
    mirror = np.array([1.0, 1.0, -1.0])  # (z, theta, -phi)
    f_phi = paper.actuation_forces(tr.eta * mirror, tr.eta_d * mirror, tr.eta_dd * mirror)
    for i in range(paper.mechanism.m):
        k = int(np.argmax(np.abs(f[:, i])))
        _holds(float(tr.t[k]), PEAK_TIME[i], f"time of the peak |f{i + 1}| [s]")
        _holds(float(f_static[i]), STATIC_SIGNED[i], f"static f{i + 1} at t = 0 [N]")
        _holds(float(np.abs(f_physical[:, i]).max()), PEAK_PHYSICAL[i], f"physical |f{i + 1}|")
        shift = float(np.abs(f_physical[:, i]).max() - np.abs(f[:, i]).max())
        _holds(shift, PHYSICAL_MINUS_PAPER[i], f"physical less paper peak {i + 1} [N]")
        _holds(float(np.abs(f_massless[:, i]).max()), PEAK_MASSLESS_LINKS[i], f"massless f{i + 1}")
        _holds(float(np.abs(f_no_gravity[:, i]).max()), PEAK_NO_GRAVITY[i], f"g = 0: f{i + 1}")
        _holds(float(np.abs(f_phi[:, i]).max()), PEAK_PHI_REVERSED[i], f"-phi: f{i + 1}")
    peak = np.abs(f).max(axis=0)
    for i in range(2):
        _holds(100 * (peak[i] / PAPER_PEAK[i] - 1), PEAK_ABOVE_PAPER_PCT[i], f"peak {i + 1} [%]")
        gap = 100 * abs(abs(f_static[i]) / PAPER_PEAK[i] - 1)
        _holds(gap, STATIC_FROM_PAPER_PCT[i], f"static {i + 1} against the paper's peak [%]")
    _holds(PAPER_PEAK[2] / peak[2], LIMB3_FACTOR, "the paper's limb 3 over pmplan's")
    theta_rev = np.array([1.0, -1.0, 1.0])
    f_theta = np.asarray(
        paper.fn.inverse_dynamics(
            eta=(tr.eta * theta_rev).T,
            eta_d=(tr.eta_d * theta_rev).T,
            eta_dd=(tr.eta_dd * theta_rev).T,
        )["f"]
    )
    assert np.abs(f_theta).max() > THETA_REVERSED_ABOVE, (
        f"(49) with theta reversed: peak {np.abs(f_theta).max():.3g} N, stated above 1e5 N"
    )
    z, theta = 0.020, 0.175

    def det_jq(phi: float) -> float:
        return float(paper.fn.ik(eta=np.array([z, theta, phi]))["det_Jq"])

    for sign in (1.0, -1.0):
        phi = brentq(lambda ph, s=sign: det_jq(s * ph), 0.05, 0.15, xtol=1e-12)
        _holds(phi, SINGULAR_PHI, f"det J_q = 0 at z = 20 mm, theta = 0.175, phi = {sign:+g} x")
