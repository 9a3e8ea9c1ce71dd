"""Benchmark of the joint reactions: the structural elimination against a 44 x 44 solve.

Measured side by side in one run, medians of repeated runs, time per state:
- "reactions paper" / "reactions energy": reaction_functions(robot, c).reactions
  (every wrench, f, deformation: one 8 x 8 symbolic solve after the body-by-body elimination);
- "deformation paper": the planner's Function (deflection, twist only);
- "44x44 numpy": rigid_system (A, b, C, c) then numpy.linalg.solve of the stacked
  44 x 44 system per state (the paper's formulation solved numerically);
- "NOC forces": robot.fn.inverse_dynamics, for scale;
- "declared paper" / "declared energy": the generic solve of the declared joints'
  Newton-Euler system closed by the 2PUR-PSR's rule (``declared_reaction_function``: an
  MX Function, CasADi's sparse QR per state; 44 x 44 / 86 x 86 KKT), for comparison.
Then the 3-PRS (statically determinate): "declared" (its shipped reactions, 42 x 42 QR
per state) and its NOC forces.
Batched: Function.map(N) on (3, N) inputs. Run: `.venv/bin/python benchmarks/bench_reactions.py`.
"""

from __future__ import annotations

import statistics
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

from pmplan import Robot
from pmplan.analysis.reactions import declared_reaction_function, reaction_functions
from pmplan.analysis.reactions.declared import declared_reaction_expressions
from pmplan.mechanisms.pur_psr.params import PhysicalConsistencyWarning

ROOT = Path(__file__).resolve().parents[1]
N_BATCH = 5_000
REPEATS = 7


def _median_time(fn, repeats: int = REPEATS) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _states(robot: Robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(3, N_BATCH) each: poses in the inner 80 % of the workspace box, rates of (49)'s size."""
    rng = np.random.default_rng(0)
    ws = robot.params.workspace
    c, h = ws.centre, 0.4 * (ws.upper - ws.lower)
    eta = (c + rng.uniform(-1, 1, (N_BATCH, 3)) * h).T
    eta_d = rng.normal(size=(3, N_BATCH)) * np.array([[0.2], [1.3], [1.3]])
    eta_dd = rng.normal(size=(3, N_BATCH)) * np.array([[1.5], [10.0], [10.0]])
    return eta, eta_d, eta_dd


def _print(rows: list[tuple[str, int, float]]) -> None:
    """The table: instructions, time per state, ratio to the NOC forces."""
    ref = {r[0]: r[2] for r in rows}["NOC forces"]
    print(f"{'case':20s}{'instructions':>14s}{'us/state (map)':>16s}{'x NOC':>8s}")
    for name, n, t in rows:
        print(f"{name:20s}{n:14d}{1e6 * t:16.2f}{t / ref:8.2f}")


def main() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        robot = Robot.preset("paper")
    eta, eta_d, eta_dd = _states(robot)
    paper, energy = reaction_functions(robot, "paper"), reaction_functions(robot, "energy")
    cases = {
        "reactions paper": paper.reactions,
        "reactions energy": energy.reactions,
        "deformation paper": paper.deformation,
        "NOC forces": robot.fn.inverse_dynamics,
        "declared paper": declared_reaction_function(robot, "paper"),
        "declared energy": declared_reaction_function(robot, "energy"),
    }
    maps = {k: f.map(N_BATCH) for k, f in cases.items()}
    rs_map = paper.rigid_system.map(N_BATCH)

    def numpy_44():
        A, b, C, cc = (np.asarray(v) for v in rs_map(eta, eta_d, eta_dd))
        A = A.reshape(42, N_BATCH, 44).transpose(1, 0, 2)
        C = C.reshape(2, N_BATCH, 44).transpose(1, 0, 2)
        K = np.concatenate([A, C], axis=1)
        rhs = np.concatenate([b.T, cc.T], axis=1)[..., None]
        return np.linalg.solve(K, rhs)

    rows = []  # each case timed in turn, REPEATS times, medians
    for name, m in maps.items():
        t = _median_time(lambda m=m: m(eta, eta_d, eta_dd))
        rows.append((name, cases[name].n_instructions(), t / N_BATCH))
    t44 = _median_time(numpy_44) / N_BATCH
    rows.append(("44x44 numpy", paper.rigid_system.n_instructions(), t44))
    print("2PUR-PSR (paper preset)")
    _print(rows)
    # agreement of the elimination and the 44 x 44 solve (paper compatibility)
    x = numpy_44()[:, 41:44, 0]
    f = np.asarray(maps["reactions paper"](eta, eta_d, eta_dd)[1]).T
    print(f"max |f (elimination) - f (44x44)| = {np.abs(f - x).max():.2e} N")
    W_c = np.asarray(maps["reactions energy"](eta, eta_d, eta_dd)[0])
    W_g = np.asarray(maps["declared energy"](eta, eta_d, eta_dd)[0])
    k = 2  # B1 (closed form) = R1 (declared): both about B1, no actuator
    d_B1 = np.abs(W_c[:, k::9] - W_g[:, k::9]).max()
    print(f"max |W_B1 (closed form) - W_R1 (declared)| = {d_B1:.2e} (N, N m)")

    prs = Robot.preset("prs")
    eta, eta_d, eta_dd = _states(prs)
    cases = {"declared": reaction_functions(prs).reactions, "NOC forces": prs.fn.inverse_dynamics}
    rows = []
    for name, fn in cases.items():
        m = fn.map(N_BATCH)
        t = _median_time(lambda m=m: m(eta, eta_d, eta_dd))
        rows.append((name, fn.n_instructions(), t / N_BATCH))
    print("3-PRS (prs preset)")
    _print(rows)
    sym = [ca.SX.sym(name, prs.n) for name in ("eta", "eta_d", "eta_dd")]
    ex = declared_reaction_expressions(prs, *sym)
    sx = ca.Function("declared_sx", sym, ca.cse(list(ex.values())))
    print(f"declared_reaction_expressions after cse: {sx.n_instructions()} instructions")


if __name__ == "__main__":
    main()
