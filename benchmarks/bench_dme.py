"""Benchmark of the DME maps (pmplan.analysis.dme): poses per second, the 61 x 41 x 41 grid.

Measured side by side in one run (medians of --repeat runs):

- build: constructing the DME Functions of a robot (once per robot);
- dme_map: ``dme.dme_map`` (closed-form singular values inside one CasADi Function,
  ``map`` over chunks), JIT-compiled (C compiler) and on CasADi's virtual machine, serial
  and threaded (the JIT compile time is printed separately: once per robot);
- matrices + numpy SVD: the mapped ``dme_matrices`` Function, then numpy's batched SVD;
- pointwise: ``dme.dme_indices`` called pose by pose from Python (with its pose checks).

    .venv/bin/python benchmarks/bench_dme.py [--robot paper|prs|FILE] [--repeat 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
import warnings

import numpy as np

from pmplan import Robot
from pmplan.analysis import dme
from pmplan.analysis.dme.batch import _stacked
from pmplan.analysis.dme.ellipsoids import _build


def median_time(fun, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fun()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def grid_points(robot: Robot, nz: int, nt: int, nphi: int) -> np.ndarray:
    ws = robot.params.workspace
    lo, hi = np.asarray(ws.lower, float), np.asarray(ws.upper, float)
    Z, T, P = np.meshgrid(
        np.linspace(lo[0], hi[0], nz),
        np.linspace(lo[1], hi[1], nt),
        np.linspace(lo[2], hi[2], nphi),
        indexing="ij",
    )
    return np.column_stack([Z.ravel(), T.ravel(), P.ravel()])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="paper", help="a preset name or a robot file")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--pointwise", type=int, default=300, help="poses for the pointwise loop")
    args = ap.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = Robot.load(args.robot)
    cpus = os.cpu_count() or 1
    print(f"robot {robot.params.name}; {cpus} CPUs; medians of {args.repeat} runs")

    t_build = median_time(lambda: _build(robot), args.repeat)
    print(f"build DME Functions: {1e3 * t_build:.1f} ms")
    fns = dme.dme_functions(robot)
    print(f"dme_indices: {fns.dme_indices.n_instructions()} SX instructions per pose")
    t0 = time.perf_counter()
    _stacked(robot, jit=True)
    print(f"JIT compile (once per robot): {time.perf_counter() - t0:.2f} s")

    pts = grid_points(robot, 61, 41, 41)
    n = pts.shape[0]
    dme.dme_map(robot, nz=5, ntheta=5, nphi=5)  # warm up the cache
    rows = []
    for jit in (True, False):
        for workers in sorted({1, min(8, cpus)}):
            t = median_time(
                lambda w=workers, j=jit: dme.dme_map(robot, workers=w, jit=j), args.repeat
            )
            kind = "JIT-compiled" if jit else "virtual machine"
            rows.append((f"dme_map, {kind}, {workers} thread(s)", t, n))

    fm = dme.dme_functions(robot).dme_matrices.map(n)

    def numpy_route():
        out = fm(eta=pts.T)
        A_T = np.asarray(out["A_T"]).reshape(3, n, 3).transpose(1, 0, 2)
        A_R = np.asarray(out["A_R"]).reshape(3, n, 3).transpose(1, 0, 2)
        ok = np.all(np.isfinite(A_T), axis=(1, 2)) & np.all(np.isfinite(A_R), axis=(1, 2))
        s_T = np.linalg.svd(A_T[ok], compute_uv=False)  # (the 3-PRS: not at zero tilt)
        s_R = np.linalg.svd(A_R[ok], compute_uv=False)
        return s_T[:, 2] / s_T[:, 0], s_R[:, 1] / s_R[:, 0]

    rows.append(("matrices (VM) + numpy SVD, 1 thread", median_time(numpy_route, args.repeat), n))

    ok_pts = pts[dme.evaluate_points(robot, pts)["status"] == dme.STATUS_OK]  # raises elsewhere
    sub = ok_pts[:: max(1, ok_pts.shape[0] // args.pointwise)][: args.pointwise]

    def pointwise():
        for eta in sub:
            dme.dme_indices(robot, eta)

    rows.append(("pointwise dme_indices (Python loop)", median_time(pointwise, 1), sub.shape[0]))

    print(f"\nfull grid 61 x 41 x 41 = {n} poses")
    print(f"{'method':44s} {'poses':>8s} {'time [s]':>10s} {'poses/s':>11s} {'vs best':>8s}")
    rates = [m / t for _, t, m in rows]
    best = max(rates)
    for (name, t, m), rate in zip(rows, rates, strict=True):
        print(f"{name:44s} {m:8d} {t:10.3f} {rate:11.0f} {best / rate:7.1f}x")
    full = {name: t for name, t, m in rows if m == n}
    print(f"\nfull-grid time, best: {min(full.values()):.2f} s")


if __name__ == "__main__":
    main()
