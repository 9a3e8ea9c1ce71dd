"""The MPC (pmplan.control.MPC) against feedforward + PD in the Exudyn engine: tracking
errors in the same run, and the step-time distribution of both controllers.

Run: .venv/bin/python benchmarks/bench_mpc.py [--result DIR] [--repeat 3]

The plan: problems/paper_min_peak_force.toml (solved into a temporary directory unless
--result gives a result directory). The plant, for every controller: the platform's
mass and inertia +20 %, rail friction 50 N s/m viscous and 5 N Coulomb, 400 N drives, and
a start kick of 0.1 mm on z and 0.1 deg on theta and phi. Printed:

- per controller (feedforward + PD at 20 Hz, the default of pmplan track; the same at
  40 Hz, the MPC's design bandwidth, to show what the bandwidth alone gives; the MPC at
  1 kHz, horizon 20): max |q error| over the run and from t = 20 ms on (after the kick),
  RMS, the same for eta per coordinate, the MPC's over the 20 Hz FF+PD's;
- the MPC's step counts (closed form, QP, QP not solved, saturated) and its step time in
  the run: p50, p99, max of the wall-clock time (time.perf_counter around MPC.step) and
  of the thread's CPU time (time.thread_time: without the time the thread waited for a
  core on a loaded machine);
- the controllers' step times outside the engine, --repeat times over the run's
  measured states (medians over the repeats of each percentile): MPC.step; feedforward +
  PD as the engine's force law computes it (the plan evaluated at t, then the PD); and
  feedforward + PD reading precomputed 1 kHz setpoints (a table row, then the PD), as a
  drive would.

Timings are of one Python thread on a machine that other jobs may share: the load
average is printed before and after, and OPENBLAS_NUM_THREADS (unset: OpenBLAS's
default threads, as a user gets them).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import pmplan  # noqa: E402
from pmplan.cli.app import main as cli  # noqa: E402
from pmplan.control.mpc import MPC, MPCOptions  # noqa: E402
from pmplan.control.tracking import (  # noqa: E402
    Mismatch,
    TrackingOptions,
    TrackingRun,
    _drive_force,
    _Reference,
    kick,
    pd_gains,
    track,
)

PROBLEM = ROOT / "problems" / "paper_min_peak_force.toml"
#: The plant's mismatch: payload [-], viscous [N s/m], Coulomb [N], force limit [N].
PAYLOAD, VISCOUS, COULOMB, F_LIMIT = 0.2, 50.0, 5.0, 400.0


def percentiles(t: np.ndarray) -> tuple[float, float, float]:
    """p50, p99, max [s]."""
    return float(np.percentile(t, 50)), float(np.percentile(t, 99)), float(t.max())


def ms(p: tuple[float, ...]) -> str:
    return "p50 {:.3f} ms, p99 {:.3f} ms, max {:.3f} ms".format(*(1e3 * v for v in p))


def errors(run: TrackingRun) -> str:
    names = run.eta_names
    e_set, e_rms = run.eta_error_settled, run.eta_error_rms
    eta = ", ".join(f"{n} {a:.2e}/{b:.2e}" for n, a, b in zip(names, e_set, e_rms, strict=True))
    return (
        f"q max {run.q_error_max.max():.2e} m, settled {run.q_error_settled.max():.2e} m, "
        f"RMS {run.q_error_rms.max():.2e} m; eta settled/RMS {eta}"
    )


def replay_mpc(result, states: list[tuple[float, np.ndarray, np.ndarray]]) -> np.ndarray:
    """MPC.step's wall and CPU times (2, k) [s] over the run's measured states, on a
    fresh MPC."""
    ctl = MPC.from_result(result, MPCOptions(f_max=F_LIMIT))
    out = np.empty((2, len(states)))
    for i, (t, q, q_d) in enumerate(states):
        t0, c0 = time.perf_counter(), time.thread_time()
        ctl.step(t, q, q_d)
        out[:, i] = time.perf_counter() - t0, time.thread_time() - c0
    return out


def replay_ffpd(result, opts, states, table: bool) -> np.ndarray:
    """Feedforward + PD's wall and CPU times (2, k) [s] per sample: from the plan
    evaluated at t (the engine's force law), or from a precomputed setpoint table (a
    drive's)."""
    robot = result.robot
    Kp, Kd = pd_gains(robot, result.evaluate(np.zeros(1)).eta[0], opts.bandwidth, opts.damping)
    out = np.empty((2, len(states)))
    if table:
        ts = np.array([s[0] for s in states])
        tr = result.evaluate(ts)
        cols = tr.extra
        m = robot.mechanism.m
        q_ref = np.column_stack([cols[f"q{i + 1}"] for i in range(m)])
        qd_ref = np.column_stack([cols[f"q{i + 1}_d"] for i in range(m)])
        f_ff = np.column_stack([cols[f"f{i + 1}"] for i in range(m)])
        lim = opts.mismatch.f_limit
        for i, (_, q, q_d) in enumerate(states):
            t0, c0 = time.perf_counter(), time.thread_time()
            f = f_ff[i] + Kp * (q_ref[i] - q) + Kd * (qd_ref[i] - q_d)
            np.clip(f, -lim, lim)
            out[:, i] = time.perf_counter() - t0, time.thread_time() - c0
        return out
    ref = _Reference(result)
    for i, (t, q, q_d) in enumerate(states):
        t0, c0 = time.perf_counter(), time.thread_time()
        _drive_force(opts, ref, Kp, Kd, t, q, q_d)
        out[:, i] = time.perf_counter() - t0, time.thread_time() - c0
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--result", default=None, help="result directory (default: solve PROBLEM)")
    ap.add_argument("--repeat", type=int, default=3, help="replays of the step timings")
    args = ap.parse_args()
    print(
        f"load average before: {os.getloadavg()[0]:.2f} (2 cores shared with other jobs); "
        f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        d = args.result
        if d is None:
            d = str(Path(tmp) / "r")
            assert cli(["solve", str(PROBLEM), "--out", d, "--quiet"]) == 0
        result = pmplan.load_result(d)
        mm = Mismatch(payload=PAYLOAD, viscous=VISCOUS, coulomb=COULOMB, f_limit=F_LIMIT,
                      kick=kick(result.robot))  # fmt: skip
        opts = TrackingOptions(mismatch=mm, mpc=MPCOptions())
        print(f"{result.name}: mismatch {mm.describe()}; engine step {opts.step:g} s")
        runs = {
            "FF+PD 20 Hz": track(result, opts, "FF+PD 20 Hz"),
            "FF+PD 40 Hz": track(result, opts.with_changes(bandwidth=40.0), "FF+PD 40 Hz"),
            "MPC": track(result, opts, "MPC", controller="mpc"),
        }
        base, mpc_run = runs["FF+PD 20 Hz"], runs["MPC"]
        print("\n== tracking errors (settled: t >= 20 ms; per eta: settled max / RMS)")
        for label, run in runs.items():
            flag = " (engine failed)" if run.failed else ""
            print(f"  {label:12s} {errors(run)}{flag}")
        q_set = mpc_run.q_error_settled.max() / base.q_error_settled.max()
        q_rms = mpc_run.q_error_rms.max() / base.q_error_rms.max()
        e_set = np.round(mpc_run.eta_error_settled / base.eta_error_settled, 3).tolist()
        e_rms = np.round(mpc_run.eta_error_rms / base.eta_error_rms, 3).tolist()
        print(
            f"  MPC / FF+PD 20 Hz: q settled x{q_set:.3f}, RMS x{q_rms:.3f}; "
            f"eta settled x{e_set}, RMS x{e_rms}"
        )
        st = mpc_run.mpc or {}
        print(
            f"\n== MPC in the run: {st['steps']} steps, {st['closed_form_steps']} closed form, "
            f"{st['warm_steps']} warm-started QP, {st['qp_steps']} DAQP "
            f"({st['qp_failed_steps']} not solved), "
            f"{st['saturated_steps']} saturated, {st['softened_steps']} softened"
        )
        steps = mpc_run.mpc_steps or {}
        print(f"  step time (wall): {ms(percentiles(steps['step_time']))}")
        print(f"  step time (CPU):  {ms(percentiles(steps['cpu_time']))}")
        for code, label in ((1, "warm-started QP"), (2, "DAQP")):
            sel = steps["path"] == code
            if sel.any():
                print(f"  {label} steps only (CPU): {ms(percentiles(steps['cpu_time'][sel]))}")
        # the run's measured states at the samples, replayed outside the engine
        Ts = mpc_run.mpc["sample_time_s"] if mpc_run.mpc else 1e-3
        idx = np.searchsorted(mpc_run.t, steps["t"] - 1e-12)
        q_d = np.gradient(mpc_run.q, mpc_run.t, axis=0)
        states = [(float(k * Ts), mpc_run.q[i], q_d[i]) for k, i in enumerate(idx)]
        rows: dict[str, list[np.ndarray]] = {
            "MPC.step": [], "FF+PD (plan at t)": [], "FF+PD (setpoint table)": []
        }  # fmt: skip
        for _ in range(args.repeat):
            rows["MPC.step"].append(replay_mpc(result, states))
            rows["FF+PD (plan at t)"].append(replay_ffpd(result, opts, states, False))
            rows["FF+PD (setpoint table)"].append(replay_ffpd(result, opts, states, True))
        print(f"\n== step times outside the engine ({len(states)} states, medians of "
              f"{args.repeat} replays)")  # fmt: skip
        for label, vals in rows.items():
            for j, kind in enumerate(("wall", "CPU")):
                per = [percentiles(v[j]) for v in vals]
                med = tuple(statistics.median(p[i] for p in per) for i in range(3))
                print(f"  {label:24s} {kind:4s} {ms(med)}")
    print(f"\nload average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
