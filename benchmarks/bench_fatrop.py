"""fatrop beside IPOPT on the shipped problems: convergence, the optimum, the verification, speed.

For every problem and interval count, three solves, each in a fresh interpreter (the
compiled-code cache on disk shared): IPOPT as shipped, IPOPT with tol = 1e-9 (a tighter
reference optimum: where IPOPT's tol = 1e-6 stops early in a flat valley, the two
solvers' objectives differ by more than their distance to this one), and fatrop.
Printed: iterations, solve time (wall, s), "ms/it": for fatrop its own search-direction
time per iteration (stats t_proc_fatrop_linear_algebra, CasADi's compute_sd_time), for
IPOPT its own time per iteration (CPU time of the solve minus the function
evaluations), "hess ms/it": the Lagrangian Hessian's evaluations per iteration (wall),
whether the solve succeeded ("ok") and passed the dense verification ("ver"), and the
relative difference of the (normalized) objective to IPOPT's and to the tight reference
(same optimum: within 0.1 % of either, succeeded and verified).

    .venv/bin/python benchmarks/bench_fatrop.py [--intervals 20 50] [--only NAME ...]
        [--fatrop-options '{"linsol_lu_fact_tol": 1e-5}']

infeasible_too_fast (must fail) and codesign_min_time (refuses fatrop: its design
parameters couple every stage) are not run. One measurement at a time (2-core machine).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = [
    "paper_min_force",
    "paper_min_force_jerk_limited",
    "paper_min_peak_force",
    "physical_min_force",
    "paper_path_time_optimal",
    "paper_min_time",
    "paper_min_deformation",
]
#: the objectives agree (relative)
SAME = 1e-3

CHILD = r"""
import dataclasses, json, sys, time, warnings
warnings.simplefilter("ignore")
import pmplan
name, n, solver, opts = sys.argv[1], int(sys.argv[2]), sys.argv[3], json.loads(sys.argv[4])
p = pmplan.load_problem(ROOT + "/problems/" + name + ".toml")
base = p.transcription.ipopt if solver == "ipopt" else {}
tr = dataclasses.replace(p.transcription, intervals=n, solver=solver, ipopt={**base, **opts})
if hasattr(tr, "continuation"):
    tr = dataclasses.replace(tr, continuation=())
r = pmplan.solve(dataclasses.replace(p, transcription=tr), raise_on_failure=False)
st = r.raw.stats if r.raw is not None else {}
it = max(r.iterations, 1)
ev = sum(v for k, v in st.items() if k.startswith("t_proc_nlp"))
print(json.dumps({"it": r.iterations, "solve": r.solve_time, "build": r.build_time,
                  "ok": bool(r.raw is not None and r.raw.success), "status": r.status,
                  "verified": bool(r.verification.passed), "objective": r.objective,
                  "sd_ms_it": 1e3 * st.get("t_proc_fatrop_linear_algebra", float("nan")) / it,
                  "solver_ms_it": 1e3 * (st.get("t_proc_solve", float("nan")) - ev) / it,
                  "hess_ms_it": 1e3 * st.get("t_wall_nlp_hess_l", float("nan")) / it}))
"""


def _child(name: str, n: int, solver: str, opts: dict) -> dict:
    """One solve in a fresh interpreter (this tree's src first)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    code = f"ROOT = {str(ROOT)!r}\n" + CHILD
    out = subprocess.run([sys.executable, "-c", code, name, str(n), solver, json.dumps(opts)],
                         capture_output=True, text=True, env=env, check=True)  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def _rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--intervals", type=int, nargs="*", default=[20, 50])
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--fatrop-options", default="{}", help="fatrop options (JSON)")
    args = ap.parse_args()
    fopts = json.loads(args.fatrop_options)
    head = (f"{'problem':30s} {'N':>3s} {'solver':12s} {'iter':>5s} {'solve s':>8s} "
            f"{'ms/it':>7s} {'ok':>3s} {'ver':>4s} {'obj':>12s} {'vs ipopt':>9s} "
            f"{'vs tight':>9s} {'hess ms/it':>10s}")  # fmt: skip
    print(
        head + "\n(ms/it: IPOPT's own time per iteration, for fatrop its search direction; "
        "hess ms/it: the Lagrangian's Hessian evaluations per iteration, wall)"
    )
    for n in args.intervals:
        for name in args.only or PROBLEMS:
            ip = _child(name, n, "ipopt", {})
            tight = _child(name, n, "ipopt", {"tol": 1e-9})
            fa = _child(name, n, "fatrop", fopts)
            rows = (("ipopt", ip, "solver_ms_it"), ("ipopt 1e-9", tight, "solver_ms_it"),
                    ("fatrop", fa, "sd_ms_it"))  # fmt: skip
            for label, r, ms in rows:
                print(_line(name if label == "ipopt" else "", n, label, r, ms, ip, tight))


def _line(name: str, n: int, label: str, r: dict, ms: str, ip: dict, tight: dict) -> str:
    """One printed row; beside the IPOPT row, the objective's distance to IPOPT's and to
    the tight reference, and for fatrop whether it is the same verified optimum."""
    same, verdict = " " * 20, ""
    if label != "ipopt":
        d_ip, d_t = _rel(r["objective"], ip["objective"]), _rel(r["objective"], tight["objective"])
        same = f" {100 * d_ip:8.3f}% {100 * d_t:8.3f}%"
    if label == "fatrop":
        agree = r["ok"] and r["verified"] and min(d_ip, d_t) < SAME
        verdict = "same optimum" if agree else "NOT the same verified optimum"
        verdict += "" if r["ok"] else f" ({r['status']})"
    ok, ver = ("y" if r["ok"] else "n"), ("y" if r["verified"] else "n")
    return (f"{name:30s} {n:3d} {label:12s} {r['it']:5d} {r['solve']:8.2f} {r[ms]:7.1f} "
            f"{ok:>3s} {ver:>4s} {r['objective']:12.6g}{same} {r['hess_ms_it']:10.1f}  "
            f"{verdict}")  # fmt: skip


if __name__ == "__main__":
    main()
