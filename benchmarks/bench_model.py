"""Benchmark of the inverse dynamics: the NOC closed form against the Lagrange formulation.

For each CasADi Function: n_instructions(), the time per state of a single call
(Python call on (3,) numpy arrays) and batched (Function.map(N) called on (3, N)
inputs), medians of repeated runs, all measured side by side in one run.
Variants: "+cse" rebuilds the same expression after casadi.cse() (common
subexpression elimination); "NOC" is robot.fn.inverse_dynamics as the Robot builds it now;
"NOC plain" the same forces J_q^-T (M_eta eta_dd + h) built from the dynamics.py
blocks without cse (the first commit's build); "NOC stacked" is dynamics.stacked_inverse_dynamics
(eq. 41 as T^T (M t_d + W t - G g) from one stacked jacobian, then cse).
The single call is timed on numpy (3,) arrays (what users pass) and on casadi DM
(without the numpy conversion). Run: `.venv/bin/python benchmarks/bench_model.py [--png FILE]`.

Then the mechanisms (issue 19): for each preset (the 2PUR-PSR's "paper" and "physical",
the 3-PRS's "prs") the model's inverse dynamics (robot.fn: the 2PUR-PSR's hand-derived
closed form, the 3-PRS's derived one) beside the model derived from the declaration
(robot.derived_fn, ``pmplan.model.derive``), and the planner's point function (forces,
q, q_d, margins; ``pmplan.planning.points.point_function``), instructions and batched
us per state side by side, with the ratio of each to the paper preset's.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

from pmplan import Robot
from pmplan.mechanisms.pur_psr.dynamics import (
    body_terms,
    inverse_3x3,
    reduced_dynamics,
    stacked_inverse_dynamics,
)
from pmplan.mechanisms.pur_psr.kinematics import closed_form_pose
from pmplan.mechanisms.pur_psr.lagrange import lagrange_inverse_dynamics
from pmplan.mechanisms.pur_psr.params import PhysicalConsistencyWarning

ROOT = Path(__file__).resolve().parents[1]
N_BATCH = 10_000
N_SINGLE = 1_000
REPEATS = 9


def _cse(fn: ca.Function) -> ca.Function:
    e, ed, edd = (ca.SX.sym(n, 3) for n in ("eta", "eta_d", "eta_dd"))
    return ca.Function(fn.name() + "_cse", [e, ed, edd], [ca.cse(fn(e, ed, edd))])


def _stacked(robot: Robot) -> ca.Function:
    e, ed, edd = (ca.SX.sym(n, 3) for n in ("eta", "eta_d", "eta_dd"))
    f = stacked_inverse_dynamics(closed_form_pose(e, robot.params), e, ed, edd, robot.params)
    return ca.Function("noc_stacked", [e, ed, edd], [ca.cse(f)])


def _plain_noc(robot: Robot) -> ca.Function:
    """The NOC closed form as robot.py first built it: J_q^-T (M_eta eta_dd + h), no cse."""
    e, ed, edd = (ca.SX.sym(n, 3) for n in ("eta", "eta_d", "eta_dd"))
    pose = closed_form_pose(e, robot.params)
    J_q_inv, _ = inverse_3x3(ca.jacobian(pose.q, e))
    M_eta, h = reduced_dynamics(body_terms(pose, e, ed, robot.params), ed, robot.params.g)
    return ca.Function("noc_plain", [e, ed, edd], [J_q_inv.T @ (M_eta @ edd + h)])


def _states(robot: Robot, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    ws = robot.params.workspace
    lo, hi = ws.lower, ws.upper
    mid, half = 0.5 * (lo + hi), 0.4 * (hi - lo)  # inner box, clear of the singular corner
    eta = rng.uniform(mid - half, mid + half, (n, 3))
    eta_d = rng.normal(size=(n, 3)) * [0.2, 1.3, 1.3]
    eta_dd = rng.normal(size=(n, 3)) * [1.5, 10.0, 10.0]
    return eta.T.copy(), eta_d.T.copy(), eta_dd.T.copy()


def _single_once(fn: ca.Function, cols) -> float:
    t0 = time.perf_counter()
    for c in cols:
        fn(*c)
    return (time.perf_counter() - t0) / len(cols)


def _batched_once(mapped: ca.Function, states) -> float:
    t0 = time.perf_counter()
    mapped(*states)
    return (time.perf_counter() - t0) / N_BATCH


def timings(fns: dict[str, ca.Function], states) -> dict[str, dict[str, float]]:
    """Medians over REPEATS of the time per state [s]: single call on numpy (3,) arrays,
    on DM, and batched with map(N_BATCH). The functions take turns within each repeat,
    so a load change on the machine hits all of them alike."""
    cols_np = [tuple(np.ascontiguousarray(a[:, k]) for a in states) for k in range(N_SINGLE)]
    cols_dm = [tuple(ca.DM(a[:, k]) for a in states) for k in range(N_SINGLE)]
    mapped = {name: fn.map(N_BATCH) for name, fn in fns.items()}
    for m in mapped.values():
        m(*states)  # warm up
    runs = {name: {"single": [], "single_dm": [], "batched": []} for name in fns}
    for _ in range(REPEATS):
        for name, fn in fns.items():
            runs[name]["single"].append(_single_once(fn, cols_np))
            runs[name]["single_dm"].append(_single_once(fn, cols_dm))
            runs[name]["batched"].append(_batched_once(mapped[name], states))
    return {n: {k: statistics.median(v) for k, v in r.items()} for n, r in runs.items()}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="paper")
    ap.add_argument("--png", default=None, help="also write a bar chart (PNG)")
    args = ap.parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        robot = Robot.load(args.robot)  # a preset name or a robot file
    noc = robot.fn.inverse_dynamics
    lag = lagrange_inverse_dynamics(robot.params)
    fns = {
        "NOC": noc,
        "NOC plain": _plain_noc(robot),
        "NOC plain+cse": _cse(_plain_noc(robot)),
        "NOC stacked": _stacked(robot),
        "Lagrange": lag,
        "Lagrange+cse": _cse(lag),
    }
    states = _states(robot, N_BATCH)
    ref = np.asarray(noc.map(N_BATCH)(*states))
    times = timings(fns, states)
    rows = {}
    for name, fn in fns.items():
        got = np.asarray(fn.map(N_BATCH)(*states))
        rows[name] = {
            "n_instructions": fn.n_instructions(),
            "single_us": 1e6 * times[name]["single"],
            "single_dm_us": 1e6 * times[name]["single_dm"],
            "batched_us": 1e6 * times[name]["batched"],
            "rel_diff": float(np.abs(got - ref).max() / np.abs(ref).max()),
        }
    base = rows["NOC"]
    print(f"robot {robot.params.name}; casadi {ca.__version__}; medians of {REPEATS} runs")
    print(
        f"single: {N_SINGLE} calls on (3,) numpy arrays or DM; "
        f"batched: map({N_BATCH}) on (3, {N_BATCH}); functions interleaved per repeat"
    )
    head = f"{'function':<14}{'n_instr':>9}{'single us':>11}{'single DM':>11}{'batched us':>12}"
    print(head + f"{'instr/NOC':>11}{'single/NOC':>12}{'batch/NOC':>11}{'max rel diff':>14}")
    for name, r in rows.items():
        print(
            f"{name:<14}{r['n_instructions']:>9d}{r['single_us']:>11.2f}"
            f"{r['single_dm_us']:>11.2f}{r['batched_us']:>12.3f}"
            f"{r['n_instructions'] / base['n_instructions']:>11.2f}"
            f"{r['single_us'] / base['single_us']:>12.2f}"
            f"{r['batched_us'] / base['batched_us']:>11.2f}{r['rel_diff']:>14.1e}"
        )
    lr = rows["Lagrange"]
    print(
        f"Lagrange / NOC: {lr['n_instructions'] / base['n_instructions']:.2f}x instructions, "
        f"{lr['batched_us'] / base['batched_us']:.2f}x batched, "
        f"{lr['single_us'] / base['single_us']:.2f}x single"
    )
    if args.png:
        from pmplan.plotting import plot_benchmark, save_figure

        fig = plot_benchmark(
            list(rows),
            [r["single_us"] for r in rows.values()],
            [r["batched_us"] for r in rows.values()],
            [r["n_instructions"] for r in rows.values()],
            title=f"inverse dynamics, robot {robot.params.name}, casadi {ca.__version__}",
        )
        save_figure(fig, args.png, dpi=90)
        print(f"wrote {args.png}")
    return rows


def _batched_us(fn: ca.Function, args: list[np.ndarray]) -> float:
    """Median batched time per state [us] of fn on N_BATCH states."""
    mapped = fn.map(N_BATCH)
    mapped(*args)
    runs = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        mapped(*args)
        runs.append((time.perf_counter() - t0) / N_BATCH)
    return 1e6 * statistics.median(runs)


def mechanisms_table(presets: tuple[str, ...] = ("paper", "physical", "prs")) -> dict:
    """The mechanisms' models side by side (module doc); returns the rows."""
    from pmplan.planning.points import point_function

    rows = {}
    for name in presets:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PhysicalConsistencyWarning)
            robot = Robot.preset(name)
        states = list(_states(robot, N_BATCH))
        hand, derived = robot.fn.inverse_dynamics, robot.derived_fn.inverse_dynamics
        pf = point_function(robot)
        f_h, f_d = (np.asarray(fn.map(N_BATCH)(*states)) for fn in (hand, derived))
        rows[name] = {
            "mechanism": robot.mechanism.title,
            "model_instr": hand.n_instructions(),
            "derived_instr": derived.n_instructions(),
            "model_us": _batched_us(hand, states),
            "derived_us": _batched_us(derived, states),
            "point_instr": pf.n_instructions(),
            "point_us": _batched_us(pf, states),
            "rel_diff": float(np.abs(f_d - f_h).max() / np.abs(f_h).max()),
        }
    base = rows[presets[0]]
    print(f"\nmechanisms: batched map({N_BATCH}), medians of {REPEATS} runs [us per state]")
    print(
        f"{'preset':<9}{'mechanism':<10}{'model':>7}{'derived':>9}{'model us':>10}"
        f"{'derived us':>11}{'point':>7}{'point us':>10}{'point/paper':>12}{'derived diff':>14}"
    )
    for name, r in rows.items():
        print(
            f"{name:<9}{r['mechanism']:<10}{r['model_instr']:>7d}{r['derived_instr']:>9d}"
            f"{r['model_us']:>10.3f}{r['derived_us']:>11.3f}{r['point_instr']:>7d}"
            f"{r['point_us']:>10.3f}{r['point_us'] / base['point_us']:>12.2f}"
            f"{r['rel_diff']:>14.1e}"
        )
    return rows


if __name__ == "__main__":
    main()
    mechanisms_table()
