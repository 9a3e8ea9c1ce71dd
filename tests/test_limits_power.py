"""A limit pmplan does not ship, declared here: the actuator power |q_i_d| |f_i| <= P_max_i.

It is a ``Limit`` subclass in this file and one registry line; nothing in src/ knows
it. A problem file with ``[limits] power_max = ...`` then reads, validates, solves and
verifies. The minimum-time plan of the paper's poses with |f_i| <= 300 N needs a peak
power of about 800 W (actuator 1); with power_max = 150 W the bound binds, the plan is
slower, and the power recomputed from the result's trajectory columns (and from the
model on its eta columns) holds the bound and rides it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pytest

from pmplan.errors import ConfigError
from pmplan.motion.trajectory import column_block
from pmplan.planning.layout import Constraints
from pmplan.planning.limits import DenseSample, Limit, excess, register_limit
from pmplan.planning.planner import solve
from pmplan.planning.problem import Problem
from pmplan.planning.problem_file import load_problem

#: The power bound of the test [W] (each actuator).
P_MAX = 150.0
#: Collocation intervals: at 20 the power between the points exceeds the bound by 1.1 %.
INTERVALS = 40
#: Usage |q_d f| / P_max the plan must reach somewhere for the bound to count as active.
RIDES = 0.99
#: docs/limits.md: the minimum-time plan without the bound needs a peak power of "about
#: 800 W" on actuator 1, the one riding its force bound (measured 803 W; held to 10 W; the
#: other actuators' peaks depend on which of the many minimum-time plans the solver
#: returns), and at 20 intervals the bounded plan's power exceeds the bound between the
#: points by 1.1 % (held to 0.1 %).
FREE_PEAK_POWER_1 = 800.0
FREE_PEAK_POWER_TOL = 10.0
OVERSHOOT_AT_20_PCT = 1.1


class PowerLimit(Limit):
    """|q_i_d| |f_i| <= power_max_i [W] (m,): q_d f / power_max in [-1, 1] at every point
    (the same set, smooth in the outputs)."""

    name = "power_max"
    keys = {"power_max": "m"}
    doc = "|q_i_d f_i| <= power_max_i, actuator power [W]"
    midpoints = True

    def add_rows(
        self, cons: Constraints, problem: Problem, pts: dict[str, ca.MX], E: ca.MX, Ed: ca.MX
    ) -> None:
        p_max = self.value(problem.limits, "power_max")
        if p_max is not None:
            P = np.asarray(p_max, float)[:, None]
            cons.add("power_max", pts["q_d"] * pts["f"] / P, -1.0, 1.0, "q_d f / power_max")

    def violations(self, problem: Problem, s: DenseSample) -> dict[str, float]:
        p_max = self.value(problem.limits, "power_max")
        if p_max is None:
            return {}
        power = np.abs(s.outputs["q_d"] * s.outputs["f"])
        return {"power_max": excess(power - p_max, p_max)}


register_limit(PowerLimit())  # the one registry line


def _problem_file(tmp_path: Path, power: Any | None, name: str = "power_min_time") -> Path:
    """paper_min_time.toml's problem with [limits] power_max = power (omitted if None)."""
    base = Path(__file__).resolve().parents[1] / "problems" / "paper_min_time.toml"
    text = base.read_text().replace('name = "paper_min_time"', f'name = "{name}"')
    if power is not None:
        text = text.replace("f_max = 300.0", f"f_max = 300.0\npower_max = {power}")
    text = text.replace("intervals = 20", f"intervals = {INTERVALS}")
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def test_power_limit_reads_into_limits_extra(tmp_path: Path) -> None:
    problem = load_problem(_problem_file(tmp_path, P_MAX))
    np.testing.assert_array_equal(
        problem.limits.extra["power_max"],
        np.full(problem.robot.mechanism.m, P_MAX),
        err_msg="a scalar power_max is one bound per actuator, in Limits.extra",
    )


@pytest.mark.parametrize(
    ("value", "reason"),
    [(-1.0, "must be positive"), ("[100.0, 200.0]", "expected a list of 3 numbers")],
)
def test_bad_power_limit_names_file_key_and_value(tmp_path: Path, value: Any, reason: str) -> None:
    path = _problem_file(tmp_path, value)
    with pytest.raises(ConfigError) as info:
        load_problem(path)
    text = str(info.value)
    assert str(path) in text and "limits.power_max" in text and reason in text, text


def test_unknown_extra_limit_is_refused(tmp_path: Path) -> None:
    import dataclasses

    problem = load_problem(_problem_file(tmp_path, P_MAX))
    limits = dataclasses.replace(problem.limits, extra={"torque_max": 1.0})
    with pytest.raises(ConfigError, match="limits.torque_max"):
        dataclasses.replace(problem, limits=limits)


def test_power_limit_solves_verifies_and_rides_the_bound(tmp_path: Path) -> None:
    free = solve(load_problem(_problem_file(tmp_path, None, "free_min_time")))
    problem = load_problem(_problem_file(tmp_path, P_MAX))
    result = solve(problem)
    assert result.success, result.status
    tol = problem.verify.limit_tol
    assert result.verification.violations["power_max"] <= tol, result.verification.violations

    cols = result.trajectory.extra
    f, q_d = column_block(cols, "f"), column_block(cols, "q", "_d")
    power = np.abs(q_d * f)  # (K, m) [W] from the trajectory's columns
    free_power = np.abs(column_block(free.trajectory.extra, "q", "_d"))
    free_power = free_power * np.abs(column_block(free.trajectory.extra, "f"))
    assert free_power.max() > 2 * P_MAX, "the test needs a plan whose power exceeds the bound"
    peak = float(free_power[:, 0].max())
    assert abs(peak - FREE_PEAK_POWER_1) <= FREE_PEAK_POWER_TOL, f"free plan: peak power {peak} W"
    assert power.max() <= P_MAX * (1 + tol), f"peak power {power.max(axis=0)} W > {P_MAX} W"
    assert power.max() >= RIDES * P_MAX, f"the bound is not active: peak {power.max()} W"
    assert result.duration > free.duration, (
        f"a binding power bound must slow the plan: {result.duration} s vs {free.duration} s"
    )

    # the forces again from the model on the dense eta columns, not the f columns
    robot = problem.robot
    traj = result.trajectory
    f_model = robot.actuation_forces(traj.eta, traj.eta_d, traj.eta_dd)
    q_d_model = robot.actuator_velocities(traj.eta, traj.eta_d)
    model_power = np.abs(f_model * q_d_model)
    assert model_power.max() <= P_MAX * (1 + tol), (
        f"peak power by the model {model_power.max(axis=0)} W exceeds {P_MAX} W"
    )


@pytest.mark.slow
def test_power_limit_at_20_intervals_overshoots_between_the_points(tmp_path: Path) -> None:
    """Why the test above uses 40 intervals: at 20, the power between the collocation
    points exceeds the bound by OVERSHOOT_AT_20_PCT (docs/limits.md)."""
    path = _problem_file(tmp_path, P_MAX, "power_20")
    path.write_text(path.read_text().replace(f"intervals = {INTERVALS}", "intervals = 20"))
    result = solve(load_problem(path), raise_on_failure=False)
    overshoot = 100 * result.verification.violations["power_max"]
    assert abs(overshoot - OVERSHOOT_AT_20_PCT) <= 0.1, f"overshoot at 20 intervals {overshoot} %"
