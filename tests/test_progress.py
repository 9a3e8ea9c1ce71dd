"""Progress of a solve: the per-iteration callback, the printed lines, --verbose/--quiet."""

from __future__ import annotations

import dataclasses
import io
import json
import re
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import pmplan
from pmplan.cli import main
from pmplan.planning.problem_file import load_problem
from pmplan.planning.progress import IterationInfo, ProgressPrinter
from pmplan.planning.transcription import build

warnings.filterwarnings("ignore", category=pmplan.mechanisms.PhysicalConsistencyWarning)

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
#: A small, well-posed problem: the jerk-limited one at 8 intervals.
INTERVALS = 8
#: Relative agreement of the callback's objective with the solver's own values.
OBJ_RTOL = 1e-9
#: One progress line.
LINE = re.compile(
    r"^iter +(\d+)  objective +-?\d\.\d{5}e[+-]\d{2}  violation \d\.\de[+-]\d{2}  "
    r"elapsed \d+\.\d{2} s$"
)


@pytest.fixture(scope="module")
def problem():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pmplan.mechanisms.pur_psr.params.PhysicalConsistencyWarning)
        p = load_problem(PROBLEMS / "paper_min_force_jerk_limited.toml")
    tr = dataclasses.replace(p.transcription, intervals=INTERVALS)
    return dataclasses.replace(p, transcription=tr)


def _small_problem_file(tmp_path: Path) -> Path:
    text = (PROBLEMS / "paper_min_force_jerk_limited.toml").read_text()
    assert "intervals = 20" in text, "the shipped problem changed: adapt the test"
    path = tmp_path / "small.toml"
    path.write_text(text.replace("intervals = 20", f"intervals = {INTERVALS}"))
    return path


#: sqpmethod's problem: paper_min_force at 5 intervals (it converges there, tests/test_sqp.py)
SQP_NAME, SQP_INTERVALS = "paper_min_force", 5


@pytest.mark.parametrize("solver", ["auto", "ipopt", "sqp"])
def test_callback_sees_every_iteration(problem, solver):
    """Every iterate of each solver that drives the callback (auto: the condensed SQP on
    this problem), from the initial guess to the solution."""
    if solver == "sqp":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", pmplan.mechanisms.PhysicalConsistencyWarning)
            problem = load_problem(PROBLEMS / f"{SQP_NAME}.toml")
        tr = dataclasses.replace(problem.transcription, intervals=SQP_INTERVALS, ipopt={})
    else:
        tr = problem.transcription
    problem = dataclasses.replace(problem, transcription=dataclasses.replace(tr, solver=solver))
    history: list[IterationInfo] = []
    result = pmplan.solve(problem, progress=history.append)
    its = [h.iteration for h in history]
    assert its == list(range(result.iterations + 1)), f"iterations seen {its}"
    assert np.all(np.diff([h.elapsed for h in history]) >= 0), "elapsed goes back"
    last = history[-1]
    assert abs(last.objective - result.objective) <= OBJ_RTOL * abs(result.objective), (
        f"last iterate's objective {last.objective} != the solution's {result.objective}"
    )
    # the converged iterate is feasible to the solvers' tolerance (1e-6 on the scaled NLP)
    assert last.violation < 1e-6, f"violation at the solution {last.violation:.3g}"
    # iteration 0 is the initial guess: its objective and violation, evaluated independently
    nlp = build(problem)
    f0 = float(ca.Function("f", [nlp.nlp["x"]], [nlp.nlp["f"]])(nlp.x0))
    g0 = np.asarray(ca.Function("g", [nlp.nlp["x"]], [nlp.nlp["g"]])(nlp.x0)).ravel()
    v0 = max(float(np.max(np.maximum(nlp.lbg - g0, g0 - nlp.ubg))), 0.0)
    assert abs(history[0].objective - f0) <= 1e-6 * abs(f0), (history[0].objective, f0)
    assert abs(history[0].violation - v0) <= 1e-6 * max(v0, 1.0), (history[0].violation, v0)


def test_printer_format_and_cadence():
    buf = io.StringIO()
    printer = ProgressPrinter(every=5, stream=buf)
    for k in range(12):
        printer(IterationInfo(k, 1.5 - 0.01 * k, 10.0 ** (-k), 0.125 * k))
    lines = buf.getvalue().splitlines()
    assert [int(LINE.match(s).group(1)) for s in lines] == [0, 5, 10], lines
    assert lines[1] == "iter    5  objective  1.45000e+00  violation 1.0e-05  elapsed 0.62 s"
    with pytest.raises(ValueError):
        ProgressPrinter(every=0)


def test_cli_solve_prints_progress_lines_then_the_summary(tmp_path, capfd):
    prob = _small_problem_file(tmp_path)
    assert main(["solve", str(prob), "--out", str(tmp_path / "a"), "--every", "5"]) == 0
    out = capfd.readouterr().out.splitlines()
    progress = [s for s in out if s.startswith("iter")]
    assert progress and all(LINE.match(s) for s in progress), progress
    its = [int(LINE.match(s).group(1)) for s in progress]
    m = re.search(r"in (\d+) iterations", "\n".join(out))
    assert m, out
    n = int(m.group(1))
    assert its == list(range(0, n + 1, 5)), f"lines at {its}, {n} iterations"
    assert any(s.startswith("  verified on") for s in out), "no verification summary"
    assert not any("inf_pr" in s for s in out), "IPOPT's own log shown by default"


def test_cli_solve_verbose_and_quiet(tmp_path, capfd):
    prob = _small_problem_file(tmp_path)
    # the default ("auto") runs the condensed SQP on this fixed-duration force problem,
    # IPOPT when asked: --verbose shows the log of the one that ran
    by_ipopt = tmp_path / "small_ipopt.toml"
    by_ipopt.write_text(
        prob.read_text().replace("[transcription]", '[transcription]\nsolver = "ipopt"')
    )
    for file, log, name in ((prob, "condensed   0 f=", "condensed"), (by_ipopt, "inf_pr", "ipopt")):
        out_dir = tmp_path / f"v_{name}"
        assert main(["solve", str(file), "--out", str(out_dir), "--verbose"]) == 0
        out = capfd.readouterr().out
        ran = json.loads((out_dir / "summary.json").read_text())["provenance"]["solver"]
        assert ran.get("ran", ran["name"]) == name, f"{file.name}: ran {ran}, expected {name}"
        assert log in out, f"--verbose: no {name} log"
        assert not any(LINE.match(s) for s in out.splitlines()), "--verbose: progress lines too"
    assert main(["solve", str(prob), "--out", str(tmp_path / "q"), "--quiet"]) == 0
    cap = capfd.readouterr()
    assert cap.out == "" and cap.err == "", f"--quiet printed {cap.out!r} {cap.err!r}"
    assert (tmp_path / "q" / "trajectory.csv").is_file()
