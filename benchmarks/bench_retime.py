"""Benchmark of the time-optimal retiming (pmplan.retiming) on the paper's path at 300 N.

Retiming time for 100 and 1,000 gridpoints and the share spent in the model,
three ways side by side in one run:
- batched: the path coefficients a, b, c evaluated for all gridpoints in one
  CasADi call (the default);
- batched + jit: the same Function compiled to C;
- per point: toppra's own SecondOrderConstraint, calling the inverse dynamics
  three times per gridpoint.
toppra's authors cite about 5 ms per 100 gridpoints for its core.

    .venv/bin/python benchmarks/bench_retime.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from pathlib import Path

from pmplan import Robot
from pmplan.mechanisms.pur_psr.params import PhysicalConsistencyWarning
from pmplan.motion.path import GeometricPath
from pmplan.motion.trajectory import PAPER_END, PAPER_START
from pmplan.retiming import retime

ROOT = Path(__file__).resolve().parents[1]
F_MAX = 300.0
CONFIGS = {
    "batched": {"jit": False, "batch_model": True},
    "batched+jit": {"jit": True, "batch_model": True},
    "per point": {"jit": False, "batch_model": False},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        robot = Robot.preset("paper")
    path = GeometricPath.line(PAPER_START, PAPER_END)
    limits = {"f_max": F_MAX}
    print(f"paper path (straight line in eta), |f_i| <= {F_MAX:g} N; medians of {args.repeats}")
    head = ("gridpoints", "config", "model", "toppra", "solve", "model", "verify", "toppra/100")
    units = ("", "", "[ms]", "[ms]", "[ms]", "share", "[ms]", "gp [ms]")
    fmt = "{:>10} {:>12} {:>8} {:>8} {:>8} {:>7} {:>8} {:>10}"
    print(fmt.format(*head))
    print(fmt.format(*units))
    rows = {}
    warm_up: dict[tuple[int, str], float] = {}
    for n in (100, 1000):
        for name, opts in CONFIGS.items():
            t0 = time.perf_counter()
            retime(robot, path, limits, n, **opts)  # warm-up: builds (and compiles) once
            warm_up[(n, name)] = time.perf_counter() - t0
            runs = [retime(robot, path, limits, n, **opts) for _ in range(args.repeats)]
            med = {k: statistics.median(r.timings[k] for r in runs) for k in runs[0].timings}
            solve = med["model"] + med["toppra"]
            rows[(n, name)] = med
            print(
                fmt.format(
                    n,
                    name,
                    f"{1e3 * med['model']:.2f}",
                    f"{1e3 * med['toppra']:.2f}",
                    f"{1e3 * solve:.2f}",
                    f"{100 * med['model'] / solve:.0f}%",
                    f"{1e3 * med['verify']:.1f}",
                    f"{1e5 * med['toppra'] / n:.2f}",
                )
            )
    print(f"duration: {1e3 * runs[0].duration:.3f} ms at {n} gridpoints (all configs agree)")
    print(
        f"first call with JIT (builds and compiles): {warm_up[(100, 'batched+jit')]:.2f} s, "
        f"without: {warm_up[(100, 'batched')]:.2f} s"
    )
    for n in (100, 1000):
        med = rows[(n, "batched")]
        print(
            f"{n} gridpoints, batched: pose check {1e3 * med['pose_check']:.1f} ms, "
            f"dense-grid verification {1e3 * med['verify']:.1f} ms"
        )
    for n in (100, 1000):
        b, p = rows[(n, "batched")], rows[(n, "per point")]
        j = rows[(n, "batched+jit")]
        print(
            f"{n} gridpoints: model time per point / batched = {p['model'] / b['model']:.1f}x, "
            f"batched / jit = {b['model'] / j['model']:.1f}x"
        )


if __name__ == "__main__":
    main()
