"""Planner speed: solves, per-iteration cost, warm re-solves, receding horizon, options.

Every figure is a median over --repeat runs, each in a fresh interpreter (its own peak
memory, no shared caches but the compiled-code cache on disk). CPU times (process time)
are printed beside wall times: on a shared machine the wall time includes waiting.
"solver ms/it" is the solver's own time per iteration: the wall time of the solve minus
the wall time of the function evaluations (CasADi's t_wall_nlp_* statistics), over the
iterations (wall, not CPU: OpenBLAS threads spinning inside MUMPS double the CPU time
without shortening anything); "linalg ms/it" the part of it in IPOPT's primal-dual
system solves (its PDSystemSolverTotal timing statistic: MUMPS's factorizations and
back-solves); "eval ms/it" the evaluations.

    .venv/bin/python benchmarks/bench_planner.py [--repeat 3] [--intervals 50]
        [--before /path/to/old/src] [--only NAME ...]
        [--sections solve,options,warm,rh,mumps,cflags,mintime] [--backends ipopt,auto,...]
        [--timeout 300]
(degree 3, as shipped). The first rows are IPOPT's (``solver = "ipopt"``, whatever the
default); --backends: other solvers beside IPOPT in the solve and warm sections ("auto":
pmplan's default, the file's options as shipped; a run over --timeout seconds is stopped
and reported as such; the warm rows of another backend: its warm re-solve from IPOPT's
solution of the unmoved problem).

Sections: solve (every shipped problem; with --before, the same with that source tree
side by side and the ratio), options (every problem with lifted / inline outputs and
IPOPT's old / new default options, side by side: the gain of the leaner KKT system and
of the linear-solver and barrier options; fatrop beside IPOPT: bench_fatrop.py),
warm (re-solve after a 2 mm / 1 deg change of the end pose, from the previous Result:
primal and dual; and with a Replanner: no build), rh (receding horizon, with
pmplan.solve and with a Replanner in each relax mode: re-plan every 10 ms
along a solved paper_min_force_jerk_limited trajectory, 20 intervals over the remaining
motion, start state disturbed, each warm-started from the last; failures and relaxed
re-plans counted, each relaxation's moved start components printed), mumps (IPOPT's MUMPS
options on paper_min_peak_force), mintime (paper_min_time with IPOPT's other barrier
strategies and Hessian options: iterations, T, solve), cflags (the compiled derivatives
at -O0/-O1/-O2: compile time with an empty cache, solve time).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = [
    "paper_min_force",
    "paper_min_force_jerk_limited",
    "paper_min_peak_force",
    "paper_min_deformation",
    "paper_min_time",
    "physical_min_force",
    "prs_min_force",
    "prs_min_time",
]
#: Pairs (problem, reference) whose solve times the solve section prints as a ratio:
#: the 3-PRS's minimum force beside the 2PUR-PSR's (issue 19: within 1.5x).
RATIOS = [("prs_min_force", "paper_min_force")]

COMMON = r"""
import dataclasses, json, resource, sys, time, warnings
warnings.simplefilter("ignore")
import numpy as np
import pmplan

def load(name, n, ipopt=None, timing=False):
    p = pmplan.load_problem(ROOT + "/problems/" + name + ".toml")
    tr = dataclasses.replace(p.transcription, intervals=n)
    if hasattr(tr, "continuation"):
        tr = dataclasses.replace(tr, continuation=())
    # IPOPT's own timing statistics (parsed by the parent: its linear algebra)
    stats = {"print_timing_statistics": "yes", "print_level": 3} if timing else {}
    tr = dataclasses.replace(tr, ipopt={**tr.ipopt, **stats, **(ipopt or {})}, solver="ipopt")
    return dataclasses.replace(p, transcription=tr)  # IPOPT's rows: IPOPT, not the default

def run(problem, **kw):
    c0 = time.process_time()
    r = pmplan.solve(problem, raise_on_failure=False, **kw)
    cpu = time.process_time() - c0
    st = r.raw.stats if r.raw is not None else {}
    ev = sum(v for k, v in st.items() if k.startswith("t_wall_nlp"))
    it = max(r.iterations, 1)
    return {"build": r.build_time, "solve": r.solve_time, "iterations": r.iterations,
            "cpu": cpu, "solver_ms_it": 1e3 * (r.solve_time - ev) / it,
            "eval_ms_it": 1e3 * ev / it, "qp_ms_it": 1e3 * st.get("t_wall_QP", float("nan")) / it,
            "ok": bool(r.success), "status": r.status,
            "terms": r.terms,
            "maxrss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
"""

SOLVE = (
    COMMON
    + r"""
name, n = sys.argv[1], int(sys.argv[2])
ipopt = json.loads(sys.argv[3]) if len(sys.argv) > 3 else None
p = load(name, n, ipopt, timing=len(sys.argv) <= 4 or sys.argv[4] == "ipopt")
if len(sys.argv) > 4:  # the solver
    tr = dataclasses.replace(p.transcription, solver=sys.argv[4])
    if sys.argv[4] == "auto":  # the default: the file's [ipopt] table as shipped
        tr = dataclasses.replace(tr, ipopt=load(name, n).transcription.ipopt)
    elif sys.argv[4] != "ipopt":  # the file's [ipopt] table holds IPOPT's options
        tr = dataclasses.replace(tr, ipopt=ipopt or {})
    try:
        p = dataclasses.replace(p, transcription=tr)
    except pmplan.errors.ConfigError as exc:  # a problem the solver refuses
        print(json.dumps({"refused": exc.reason}))
        sys.exit(0)
if len(sys.argv) > 5:  # "lifted" or "inline" outputs
    tr = dataclasses.replace(p.transcription, lifted=sys.argv[5] == "lifted")
    p = dataclasses.replace(p, transcription=tr)
print(json.dumps(run(p)))
"""
)

WARM = (
    COMMON
    + r"""
from pmplan.planning.problem import BoundaryState
name, n = sys.argv[1], int(sys.argv[2])
solver = sys.argv[3] if len(sys.argv) > 3 else "ipopt"
p = load(name, n)
first = pmplan.solve(p)  # IPOPT's: the nearby primal-dual solution every backend starts from
delta = np.array([-0.002, np.radians(-1), 0.0])
moved = dataclasses.replace(p, end=BoundaryState(p.end.eta + delta))
if solver != "ipopt":
    try:  # auto: the file's options table as shipped; another solver: its defaults
        opts = moved.transcription.ipopt if solver == "auto" else {}
        moved = dataclasses.replace(moved, transcription=dataclasses.replace(
            moved.transcription, solver=solver, ipopt=opts))
    except pmplan.errors.ConfigError as exc:  # a problem the solver refuses
        print(json.dumps({"refused": exc.reason}))
        sys.exit(0)
if solver != "ipopt":  # warm only (its cold solves: the solve section); the Replanner
    warm = run(moved, initial_guess=first)  # keeps an IPOPT instance
    print(json.dumps({"cold": None, "warm": warm, "replan": None}))
    sys.exit(0)
cold = run(moved)
warm = run(moved, initial_guess=first)
rp = pmplan.Replanner(p)
rp.solve()
t0 = time.perf_counter()
r = rp.solve(end=moved.end, raise_on_failure=False)
replan = {"solve": r.solve_time, "iterations": r.iterations, "total": time.perf_counter() - t0,
          "ok": bool(r.success)}
print(json.dumps({"cold": cold, "warm": warm, "replan": replan}))
"""
)

RH = (
    COMMON
    + r"""
from pmplan.motion.trajectory import Trajectory
from pmplan.planning.problem import BoundaryState, Horizon
from pmplan.planning.warmstart import WarmStart
name, n, step, dist, mode = sys.argv[1], int(sys.argv[2]), 0.010, float(sys.argv[3]), sys.argv[4]
p = load(name, n)
relax = mode.split(":")[1] if mode.startswith("replanner:") else None
rp = pmplan.Replanner(p, relax=relax) if relax is not None else None
prev = rp.solve() if rp is not None else pmplan.solve(p)
T = p.horizon.duration
rng = np.random.default_rng(0)
times, totals, iters, fails, relaxed = [], [], [], 0, []
t_now = 0.0
while T - t_now - step > 0.1:                     # re-plan while >= 100 ms remain
    tr = prev.trajectory
    keep = tr.t >= step - 1e-12
    shifted = Trajectory(tr.t[keep] - step, tr.eta[keep], tr.eta_d[keep], tr.eta_dd[keep])
    t_now += step
    x = [np.array([np.interp(step, tr.t, v[:, i]) for i in range(3)])
         for v in (tr.eta, tr.eta_d, tr.eta_dd)]
    eta = x[0] + dist * rng.normal(size=3) * np.array([1e-3, np.radians(1), np.radians(1)])
    eta = np.clip(eta, p.limits.eta_lower, p.limits.eta_upper)
    start = BoundaryState(eta, x[1], x[2])
    t0 = time.perf_counter()
    if rp is not None:
        r = rp.solve(start=start, duration=T - t_now, initial_guess=shifted,
                     raise_on_failure=False)
    else:
        q = dataclasses.replace(p, start=start, horizon=Horizon(duration=T - t_now))
        r = pmplan.solve(q, raise_on_failure=False,
                         initial_guess=WarmStart(shifted, "<previous plan>", None, prev.raw))
    totals.append(time.perf_counter() - t0)
    rel = r.relaxation
    if rel is not None and rel.verified:   # a plan from the nearest feasible start
        relaxed.append({"t": round(t_now, 3), "changes": rel.changes, "units": rel.units,
                        "scaled_l1": rel.scaled_l1, "first": rel.first_status})
        prev = r
    elif not r.success:
        fails += 1
    else:
        prev = r
    times.append(r.solve_time); iters.append(r.iterations)
print(json.dumps({"times": times, "totals": totals, "iterations": iters, "fails": fails,
                  "relaxed": relaxed}))
"""
)


def _child(
    code: str,
    args: list[str],
    env: dict[str, str] | None = None,
    src: str | None = None,
    timeout: float | None = None,
):
    """Run ``code`` in a fresh interpreter with ROOT and (optionally) another source tree;
    with a timeout [s]: None when it runs longer."""
    e = dict(os.environ, **(env or {}))
    e["PYTHONPATH"] = src or str(ROOT / "src")
    pre = f"ROOT = {str(ROOT)!r}\n"
    try:
        out = subprocess.run([sys.executable, "-c", pre + code, *args], capture_output=True,
                             text=True, env=e, check=True, timeout=timeout)  # fmt: skip
    except subprocess.TimeoutExpired:
        return None
    res = json.loads(out.stdout.strip().splitlines()[-1])
    # IPOPT's primal-dual system solves (factorizations and back-solves: its linear
    # algebra), wall time, summed over the solves the child printed
    la = [float(v) for v in re.findall(r"PDSystemSolverTotal\.*:.*wall:\s*([0-9.]+)", out.stdout)]
    if isinstance(res, dict) and "iterations" in res:
        res["linalg_ms_it"] = 1e3 * sum(la[-1:]) / max(res["iterations"], 1) if la else float("nan")
    return res


def _med(runs: list[dict], key: str) -> float:
    return statistics.median(float(r[key]) for r in runs)


def _row(label: str, runs: list[dict]) -> str:
    return (
        f"{label:30s} {_med(runs, 'build'):7.2f} {_med(runs, 'solve'):7.2f} "
        f"{_med(runs, 'cpu'):7.2f} {_med(runs, 'iterations'):5.0f} "
        f"{_med(runs, 'solver_ms_it'):9.1f} {_med(runs, 'linalg_ms_it'):9.1f} "
        f"{_med(runs, 'eval_ms_it'):8.1f} "
        f"{_med(runs, 'maxrss_MB'):7.0f} {'ok' if all(r['ok'] for r in runs) else 'FAIL':>5s}"
    )


HEADER = (
    f"{'':30s} {'build s':>7s} {'solve s':>7s} {'cpu s':>7s} {'iter':>5s} "
    f"{'solver ms/it':>9s} {'linalg ms/it':>9s} {'eval ms/it':>8s} {'peak MB':>7s} {'':>5s}"
)


def _backend_rows(name: str, args, ipopt_runs: list[dict]) -> None:
    """The solve rows of the other --backends beside IPOPT's (the ratio of their solve
    times; "QP ms/it": sqpmethod's QP solves per iteration; a run over --timeout: so)."""
    for backend in [b for b in args.backends.split(",") if b != "ipopt"]:
        runs = []
        for _ in range(args.repeat):
            r = _child(SOLVE, [name, str(args.intervals), "{}", backend], timeout=args.timeout)
            if r is None:
                print(f"  {backend:28s} over {args.timeout:.0f} s (stopped)")
                break
            if "refused" in r:
                print(f"  {backend:28s} refused: {r['refused']}")
                break
            runs.append(r)
        if len(runs) == args.repeat:
            ratio = _med(runs, "solve") / _med(ipopt_runs, "solve")
            qp = _med(runs, "qp_ms_it")
            status = runs[0]["status"] if not all(r["ok"] for r in runs) else ""
            tail = f"   {backend}/ipopt solve {ratio:.2f}, QP ms/it {qp:.1f} {status}"
            print(_row(f"  {backend}", runs) + tail)


def section_solve(args) -> None:
    print(f"\n== solve: {args.intervals} intervals, degree 3\n{HEADER}")
    medians = {}
    for name in args.only or PROBLEMS:
        runs = [_child(SOLVE, [name, str(args.intervals)]) for _ in range(args.repeat)]
        medians[name] = _med(runs, "solve")
        print(_row(name, runs))
        _backend_rows(name, args, runs)
        if args.before:
            old = [_child(SOLVE, [name, str(args.intervals)], src=args.before)
                   for _ in range(args.repeat)]  # fmt: skip
            print(
                _row("  before", old)
                + f"   after/before solve {_med(runs, 'solve') / _med(old, 'solve'):.2f}"
            )
    for name, ref in RATIOS:
        if name in medians and ref in medians:
            print(f"solve {name} / {ref}: {medians[name] / medians[ref]:.2f}")


def section_warm(args) -> None:
    print(
        f"\n== warm re-solve after a 2 mm / 1 deg change of the end pose ({args.intervals} "
        "intervals): pmplan.solve cold, pmplan.solve warm (a new build), Replanner (no build;"
        " total: guess + solve + verification)"
    )
    print(f"{'':30s} {'cold s':>7s} {'iter':>5s} {'warm s':>7s} {'iter':>5s} {'ratio':>6s} "
          f"{'replan s':>8s} {'iter':>5s} {'total s':>7s}")  # fmt: skip
    for name in args.only or PROBLEMS:
        for backend in args.backends.split(","):
            limit = None if backend == "ipopt" else args.timeout
            label = name if backend == "ipopt" else f"  {backend} (from IPOPT's solution)"
            runs = []
            for _ in range(args.repeat):
                r = _child(WARM, [name, str(args.intervals), backend], timeout=limit)
                if r is None:
                    print(f"{label:30s} over {args.timeout:.0f} s (stopped)")
                    break
                if "refused" in r:
                    print(f"{label:30s} refused: {r['refused']}")
                    break
                runs.append(r)
            if len(runs) < args.repeat:
                continue
            warm = [r["warm"] for r in runs]
            cold = [r["cold"] for r in runs if r["cold"] is not None]
            ok = "" if all(r["ok"] for r in cold + warm) else "  FAILED: " + warm[0]["status"]
            first = (f"{_med(cold, 'solve'):7.3f} {_med(cold, 'iterations'):5.0f}" if cold
                     else f"{'-':>7s} {'-':>5s}")  # fmt: skip
            ratio = f"{_med(cold, 'solve') / _med(warm, 'solve'):6.1f}" if cold else f"{'-':>6s}"
            line = (f"{label:30s} {first} {_med(warm, 'solve'):7.3f} "
                    f"{_med(warm, 'iterations'):5.0f} {ratio}")  # fmt: skip
            rep = [r["replan"] for r in runs if r["replan"] is not None]
            if rep:
                ok += "" if all(r["ok"] for r in rep) else "  replan FAILED"
                line += (f" {_med(rep, 'solve'):8.3f} {_med(rep, 'iterations'):5.0f} "
                         f"{_med(rep, 'total'):7.3f}")  # fmt: skip
            print(line + ok)


def _p95(values: list[float]) -> float:
    ts = sorted(values)
    return ts[min(len(ts) - 1, int(round(0.95 * (len(ts) - 1))))]


def section_rh(args) -> None:
    print(
        "\n== receding horizon: re-plan every 10 ms, 20 intervals over the remaining motion"
        " (solve: IPOPT's call; total: the whole re-plan, guess + solve + verification);"
        " pmplan.solve never relaxes, a Replanner by its relax mode"
    )
    for mode in ("solve", "replanner:never", "replanner:on_failure", "replanner:always"):
        for dist in (0.0, 0.1):
            r = _child(RH, ["paper_min_force_jerk_limited", "20", str(dist), mode])
            ts, tot = r["times"], r["totals"]
            print(f"{mode:20s} disturbance {dist:.1f} mm / {dist:.1f} deg (1 sigma): "
                  f"{len(ts)} re-plans, solve median {1e3 * statistics.median(ts):.0f} ms, "
                  f"p95 {1e3 * _p95(ts):.0f} ms; total median "
                  f"{1e3 * statistics.median(tot):.0f} ms, p95 {1e3 * _p95(tot):.0f} ms; "
                  f"median {statistics.median(r['iterations']):.0f} iterations, "
                  f"{r['fails']} failed, {len(r['relaxed'])} relaxed")  # fmt: skip
            for rel in r["relaxed"]:
                moved = ", ".join(f"{k} {v:+.3g} {rel['units'][k]}"
                                  for k, v in rel["changes"].items())  # fmt: skip
                first = f" (first: {rel['first']})" if rel["first"] else ""
                print(f"    relaxed at t = {rel['t']:.2f} s: {moved}; scaled L1 "
                      f"{rel['scaled_l1']:.3g}{first}")  # fmt: skip


MUMPS = [
    ("defaults (AMD, adaptive mu)", {}),
    ("mumps_pivot_order 7 (auto)", {"mumps_pivot_order": 7}),
    ("mu_strategy monotone", {"mu_strategy": "monotone"}),
    ("mumps_pivtol 1e-8", {"mumps_pivtol": 1e-8}),
    ("mumps_permuting_scaling 0", {"mumps_permuting_scaling": 0, "mumps_scaling": 0}),
    ("mumps_pivot_order 5 (METIS)", {"mumps_pivot_order": 5}),
    ("nlp_scaling_method none", {"nlp_scaling_method": "none"}),
]


#: IPOPT's barrier and Hessian options tried on the minimum time (issue 20's target, 1 s;
#: "qf": the adaptive barrier's quality function)
MINTIME = [
    ("defaults (adaptive, quality fn)", {}),
    ("mu_oracle probing", {"mu_oracle": "probing"}),
    ("mu_oracle loqo", {"mu_oracle": "loqo"}),
    ("qf max_section_steps 1", {"quality_function_max_section_steps": 1}),
    ("qf max_section_steps 3", {"quality_function_max_section_steps": 3}),
    ("never-monotone-mode", {"adaptive_mu_globalization": "never-monotone-mode"}),
    ("kkt-error globalization", {"adaptive_mu_globalization": "kkt-error"}),
    ("qf norm_type 2-norm", {"quality_function_norm_type": "2-norm"}),
    ("qf centrality log", {"quality_function_centrality": "log"}),
    ("qf balancing_term cubic", {"quality_function_balancing_term": "cubic"}),
    ("mu_strategy monotone", {"mu_strategy": "monotone"}),
    ("neg_curv_test_tol 1e-12", {"neg_curv_test_tol": 1e-12}),
    ("limited-memory Hessian", {"hessian_approximation": "limited-memory"}),
]

#: IPOPT's options before pmplan 0.2 (the monotone barrier, MUMPS's automatic ordering)
OLD_OPTIONS = {"mu_strategy": "monotone", "mumps_pivot_order": 7}
VARIANTS = [
    ("lifted, old options (0.1)", OLD_OPTIONS, "lifted"),
    ("inline, old options", OLD_OPTIONS, "inline"),
    ("lifted, new options", {}, "lifted"),
    ("inline, new options (0.2)", {}, "inline"),
]


def section_options(args) -> None:
    print(f"\n== transcription and IPOPT options ({args.intervals} intervals): lifted / inline "
          "outputs, old / new defaults; ratios against 0.1\n" + HEADER)  # fmt: skip
    for name in args.only or PROBLEMS:
        print(name)
        base: list[dict] = []
        for label, opts, outputs in VARIANTS:
            runs = [_child(SOLVE, [name, str(args.intervals), json.dumps(opts), "ipopt", outputs])
                    for _ in range(args.repeat)]  # fmt: skip
            base = base or runs
            gain = _med(base, "solver_ms_it") / _med(runs, "solver_ms_it")
            ratio = f"  solve {_med(base, 'solve') / _med(runs, 'solve'):4.1f}x, ms/it {gain:4.1f}x"
            print(_row("  " + label, runs) + (ratio if runs is not base else ""))


def section_mumps(args) -> None:
    name = "paper_min_peak_force"
    print(f"\n== IPOPT's linear-solver options ({name}, {args.intervals} intervals)\n{HEADER}")
    for label, opts in MUMPS:
        runs = [_child(SOLVE, [name, str(args.intervals), json.dumps(opts)])
                for _ in range(args.repeat)]  # fmt: skip
        print(_row(label, runs))


def section_mintime(args) -> None:
    """paper_min_time with each of MINTIME's IPOPT options: iterations, T [s], solve."""
    name = "paper_min_time"
    print(f"\n== IPOPT's barrier and Hessian options ({name}, {args.intervals} intervals)")
    print(f"{HEADER} {'T s':>9s}")
    for label, opts in MINTIME:
        runs = [_child(SOLVE, [name, str(args.intervals), json.dumps(opts)])
                for _ in range(args.repeat)]  # fmt: skip
        T = _med([r["terms"] for r in runs], "time")
        print(f"{_row(label, runs)} {T:9.6f}")


def section_cflags(args) -> None:
    name = "paper_min_peak_force"
    print(f"\n== compiled derivatives ({name}, {args.intervals} intervals): empty cache, then warm")
    print(HEADER)
    for flags in ("-O0", "-O1", "-O2"):
        with tempfile.TemporaryDirectory() as cache:
            env = {"PMPLAN_CFLAGS": flags, "PMPLAN_CACHE": cache}
            first = _child(SOLVE, [name, str(args.intervals)], env=env)
            again = [_child(SOLVE, [name, str(args.intervals)], env=env)
                     for _ in range(args.repeat)]  # fmt: skip
        print(_row(f"{flags}: compile + build", [first]))
        print(_row(f"{flags}: cached", again))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--intervals", type=int, default=50)
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--before", default=None, help="another source tree (its src/) to compare")
    ap.add_argument("--sections", default="solve,options,warm,rh,mumps,mintime,cflags")
    ap.add_argument("--backends", default="ipopt",
                    help="solvers side by side in solve and warm: e.g. ipopt,sqp")  # fmt: skip
    ap.add_argument("--timeout", type=float, default=300.0,
                    help="[s] per run of a backend other than IPOPT")  # fmt: skip
    args = ap.parse_args()
    for sec in args.sections.split(","):
        {"solve": section_solve, "options": section_options, "warm": section_warm,
         "rh": section_rh, "mumps": section_mumps, "mintime": section_mintime,
         "cflags": section_cflags}[sec](args)  # fmt: skip


if __name__ == "__main__":
    main()
