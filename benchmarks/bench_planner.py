"""Planner speed: build time, solve time, iterations and peak memory per shipped problem.

Each problem runs at 50 intervals of degree 3 (override with --intervals/--degree) in
its own subprocess (so that peak memory is its own), --repeat times; medians printed.
For comparison, the issue quotes a hand-rolled CasADi planner (virtual-power forces,
quasi-Newton) on this machine: about 5 s (min peak), 38 s / 671 iterations (force_l2)
and 130 s / 525 iterations (minimum time).

    .venv/bin/python benchmarks/bench_planner.py [--repeat 1] [--intervals 50] [--compare-vm]

--compare-vm also runs each problem with PMPLAN_NO_COMPILE=1 (the same NLP, with the
per-point derivatives evaluated in CasADi's virtual machine) and prints the ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = [
    "paper_min_force",
    "paper_min_force_jerk_limited",
    "paper_min_peak_force",
    "paper_min_deformation",
    "paper_min_time",
    "physical_min_force",
]
REFERENCE_S = {"paper_min_peak_force": 5.0, "paper_min_force": 38.0, "paper_min_time": 130.0}

CHILD = r"""
import dataclasses, json, resource, sys, time, warnings
warnings.simplefilter("ignore")
import pmplan
from pmplan.planning.transcription import build
problem = pmplan.load_problem(sys.argv[1])
tr = dataclasses.replace(problem.transcription, intervals=int(sys.argv[2]), degree=int(sys.argv[3]))
problem = dataclasses.replace(problem, transcription=tr)
r = pmplan.solve(problem, raise_on_failure=False)
print(json.dumps({"build": r.build_time, "solve": r.solve_time, "iterations": r.iterations,
                  "status": r.status, "verified": r.verification.passed,
                  "objective": r.objective, "maxrss_MB": resource.getrusage(
                      resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def _run(name: str, args, vm: bool) -> dict:
    """One solve in a fresh interpreter; vm: PMPLAN_NO_COMPILE=1 (derivatives in the VM)."""
    env = dict(os.environ, **({"PMPLAN_NO_COMPILE": "1"} if vm else {}))
    cmd = [sys.executable, "-c", CHILD, str(ROOT / "problems" / f"{name}.toml")]
    cmd += [str(args.intervals), str(args.degree)]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--intervals", type=int, default=50)
    ap.add_argument("--degree", type=int, default=3)
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--compare-vm", action="store_true")
    args = ap.parse_args()
    print(
        f"{'problem':24s} {'build s':>8s} {'solve s':>8s} {'iter':>5s} {'peak MB':>8s} "
        f"{'status':>28s} {'ref s':>6s} {'ratio':>6s}"
    )
    keys = ("build", "solve", "iterations", "maxrss_MB")
    for name in args.only or PROBLEMS:
        runs = [_run(name, args, vm=False) for _ in range(args.repeat)]
        med = {k: statistics.median(r[k] for r in runs) for k in keys}
        ref = REFERENCE_S.get(name)
        ratio = f"{ref / med['solve']:6.1f}" if ref else "     -"
        print(
            f"{name:24s} {med['build']:8.2f} {med['solve']:8.2f} {med['iterations']:5.0f} "
            f"{med['maxrss_MB']:8.0f} {runs[-1]['status']:>28s} {ref or '-':>6} {ratio}"
        )
        if args.compare_vm:
            vm = [_run(name, args, vm=True) for _ in range(args.repeat)]
            vm_med = {k: statistics.median(r[k] for r in vm) for k in keys}
            print(
                f"{'  the same in the VM':24s} {vm_med['build']:8.2f} {vm_med['solve']:8.2f} "
                f"{vm_med['iterations']:5.0f} {vm_med['maxrss_MB']:8.0f} "
                f"{'compiled derivatives: x faster':>28s} {'':>6} "
                f"{vm_med['solve'] / med['solve']:6.1f}"
            )


if __name__ == "__main__":
    main()
