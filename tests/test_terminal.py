"""Progress bars of long computations: shown (and complete) on a terminal, silent otherwise."""

from __future__ import annotations

import io

import numpy as np
import pytest
from states import load_robot, random_poses
from tqdm import tqdm

import pmplan.analysis.dme.batch as dme_batch
import pmplan.crosscheck.settings as engine_settings
import pmplan.retiming.bridge as bridge
from pmplan import terminal
from pmplan.analysis.dme import evaluate_points
from pmplan.crosscheck import EngineSettings, engine_inverse_dynamics
from pmplan.motion.path import GeometricPath
from pmplan.motion.trajectory import PAPER_END, PAPER_START, paper_trajectory
from pmplan.retiming import RetimeLimits, retime


class FakeTTY(io.StringIO):
    """A text stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


@pytest.fixture
def bars(monkeypatch):
    """Every bar the modules make goes to a FakeTTY; the bars are collected."""
    made: list[tqdm] = []

    def on_tty(total, desc, unit="it", **kw):
        bar = terminal.progress_bar(total, desc, unit, file=FakeTTY(), **kw)
        made.append(bar)
        return bar

    for module in (dme_batch, engine_settings, bridge):
        monkeypatch.setattr(module, "progress_bar", on_tty)
    return made


@pytest.fixture(scope="module")
def robot():
    return load_robot("paper")


def test_bar_silent_when_stderr_is_not_a_terminal(capfd):
    with terminal.progress_bar(10, "work") as bar:
        assert bar.disable, "a bar is shown on a non-terminal"
        bar.update(10)
    assert capfd.readouterr().err == ""


def test_bar_drawn_on_a_terminal():
    tty = FakeTTY()
    with terminal.progress_bar(4, "work", unit="pose", file=tty, mininterval=0) as bar:
        assert not bar.disable
        bar.update(2)
        assert "work" in tty.getvalue() and "2/4" in tty.getvalue(), tty.getvalue()
        bar.update(2)
    assert tty.getvalue().endswith("\r"), "the bar is not cleared at the end (leave=False)"


def test_dme_bar_counts_every_pose(robot, bars):
    eta = random_poses(robot, 50, seed=21)
    evaluate_points(robot, eta, chunk=16, jit=False)
    assert len(bars) == 1 and bars[0].total == 50 and bars[0].n == 50, bars


def test_retime_bar_counts_both_passes(robot, bars):
    grid = 40
    retime(robot, GeometricPath.line(PAPER_START, PAPER_END), RetimeLimits(f_max=300.0), grid)
    assert len(bars) == 1
    b = bars[0]
    assert b.total == 2 * (grid - 1) and b.n == b.total, f"bar at {b.n} of {b.total}"


def test_crosscheck_bar_counts_every_step(robot, bars):
    r = engine_inverse_dynamics(robot, paper_trajectory(51), EngineSettings(step=1e-2))
    assert len(bars) == 1
    b = bars[0]
    assert b.n == b.total and b.total >= r.n_steps, f"bar at {b.n} of {b.total}, {r.n_steps}"
    assert np.isfinite(r.f_engine).all()
