"""``pmplan track RESULT_DIR --out DIR``: closed-loop tracking of a plan in the Exudyn engine.

Feedforward from pmplan plus PD on q (gains from --bandwidth and --damping, or the
[controller] table of --config), on the engine's model of the robot, optionally
mismatched (--payload %, --viscous, --coulomb rail friction, --f-limit); compared with
the same PD without feedforward (unless --no-compare); with --mpc also the
model-predictive controller (``pmplan.control.MPC``: a QP per control step over
--horizon intervals of --sample-time, force limit --f-limit, the robot file's box and
strokes) against the same plant. --kick-mm, --kick-deg start the plant off the plan's
start pose (every length coordinate by the mm, every angle by the degrees). Writes into
--out (atomically):

- ``tracking_<run>.csv`` per run: t [s], q1..qm _ref and engine [m], eta's names (the
  mechanism's, e.g. z, theta, phi) _ref and engine [SI], the platform point Px, Py, Pz
  _ref and engine [m], its rotation error [rad], f1..fm _plan and given by the drives [N];
- ``summary.json``: per run the largest errors of q, eta, the platform's position (its
  parasitic translations included) and rotation, the forces, the findings
  (stated errors exceeded, the engine stopping, drives at their limit), and the ratio of
  the feedforward + PD errors to PD alone;
- with --mpc, ``mpc_steps.csv``: per control step t [s], path (0 closed form, 1 warm
  start, 2 DAQP), qp_solved, saturated, slack, step_time, cpu_time [s], f1..fm [N];
  summary.json has its step counts, the saturated steps and the step-time p50, p99 and
  max, and the MPC's errors over feedforward + PD's (max, settled, RMS);
- ``tracking.png``.

A motion that is not tracked within the stated errors (--q-tol, --eta-tol) is a finding,
printed and written, with exit status 0.

--config FILE (TOML): [controller] bandwidth_hz, damping, feedforward, step_s, q_tol_m,
eta_tol, settle_s; [mismatch] payload_percent, viscous_Ns_per_m, coulomb_N,
coulomb_speed_m_per_s, f_limit_N, kick_mm, kick_deg; [mpc] horizon, sample_time_s,
bandwidth_hz, damping, observer_gain (a [mpc] table runs the MPC, as --mpc does).
Options given on the command line override the file.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path
from typing import Any

from pmplan.cli.common import finite_float
from pmplan.errors import ConfigError
from pmplan.io.toml import read_toml

#: Keys of --config: table -> key -> (field, scale to SI).
CONFIG_KEYS: dict[str, dict[str, tuple[str, float]]] = {
    "controller": {
        "bandwidth_hz": ("bandwidth", 1.0),
        "damping": ("damping", 1.0),
        "feedforward": ("feedforward", 1.0),
        "step_s": ("step", 1.0),
        "q_tol_m": ("q_tol", 1.0),
        "eta_tol": ("eta_tol", 1.0),
        "settle_s": ("settle", 1.0),
    },
    "mismatch": {
        "payload_percent": ("payload", 0.01),
        "viscous_Ns_per_m": ("viscous", 1.0),
        "coulomb_N": ("coulomb", 1.0),
        "coulomb_speed_m_per_s": ("coulomb_speed", 1.0),
        "f_limit_N": ("f_limit", 1.0),
        "kick_mm": ("kick_mm", 1.0),
        "kick_deg": ("kick_deg", 1.0),
    },
    "mpc": {
        "horizon": ("mpc_horizon", 1.0),
        "sample_time_s": ("mpc_sample_time", 1.0),
        "bandwidth_hz": ("mpc_bandwidth", 1.0),
        "damping": ("mpc_damping", 1.0),
        "observer_gain": ("mpc_observer_gain", 1.0),
    },
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("track", help="closed-loop tracking of a result in the Exudyn engine")
    p.add_argument("result", help="result directory of pmplan solve")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--config", default=None, help="TOML file: [controller], [mismatch], [mpc]")
    p.add_argument("--bandwidth", type=finite_float(), default=None, help="PD bandwidth [Hz] (20)")
    p.add_argument("--damping", type=finite_float(), default=None, help="PD damping ratio [-] (1)")
    p.add_argument("--no-feedforward", action="store_true", help="PD alone")
    p.add_argument("--no-compare", action="store_true", help="skip the run without feedforward")
    p.add_argument("--step", type=finite_float(), default=None, help="engine time step [s] (5e-4)")
    p.add_argument("--q-tol", type=finite_float(), default=None, help="stated q error [m] (1e-5)")
    p.add_argument(
        "--eta-tol", type=finite_float(), default=None, help="stated eta error [m, rad] (1e-4)"
    )
    p.add_argument("--payload", type=finite_float(), default=None, help="payload mismatch [%%] (0)")
    p.add_argument(
        "--viscous", type=finite_float(), default=None, help="rail viscous friction [N s/m]"
    )
    p.add_argument("--coulomb", type=finite_float(), default=None, help="rail Coulomb friction [N]")
    p.add_argument("--f-limit", type=finite_float(), default=None, help="actuator force limit [N]")
    p.add_argument("--kick-mm", type=finite_float(), default=None, help="start kick, lengths [mm]")
    p.add_argument("--kick-deg", type=finite_float(), default=None, help="start kick, angles [deg]")
    p.add_argument("--mpc", action="store_true", help="also run the MPC against the same plant")
    p.add_argument("--horizon", type=int, default=None, help="MPC horizon [intervals] (20)")
    p.add_argument(
        "--sample-time", type=finite_float(), default=None, help="MPC sample time [s] (1e-3)"
    )
    p.add_argument(
        "--mpc-bandwidth", type=finite_float(), default=None, help="MPC design bandwidth [Hz] (40)"
    )
    p.add_argument("--force", action="store_true", help="overwrite an existing output directory")
    p.set_defaults(func=run)


def _from_config(path: str) -> dict[str, Any]:
    """Fields of TrackingOptions and Mismatch from a --config file (SI units)."""
    data = read_toml(Path(path), "tracking configuration")
    out: dict[str, Any] = {}
    for table, content in data.items():
        if table not in CONFIG_KEYS or not isinstance(content, dict):
            raise ConfigError(path, table, content, f"expected a table {sorted(CONFIG_KEYS)}")
        for key, value in content.items():
            if key not in CONFIG_KEYS[table]:
                raise ConfigError(
                    path,
                    f"{table}.{key}",
                    value,
                    f"unknown key; expected {sorted(CONFIG_KEYS[table])}",
                )
            name, scale = CONFIG_KEYS[table][key]
            if name == "mpc_horizon":
                if isinstance(value, bool) or not isinstance(value, int):
                    raise ConfigError(path, f"{table}.{key}", value, "expected an integer")
                out[name] = value
            elif name == "feedforward":
                if not isinstance(value, bool):
                    raise ConfigError(path, f"{table}.{key}", value, "expected true or false")
                out[name] = value
            elif isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(path, f"{table}.{key}", value, "expected a number")
            else:
                out[name] = float(value) * scale
    return out


def options_from_args(args: argparse.Namespace) -> tuple[Any, tuple[float, float] | None]:
    """TrackingOptions from --config and the options (ConfigError for bad values), and the
    start kick (length [m], angle [rad]) or None (``tracking.kick`` makes the robot's)."""
    from pmplan.control.mpc import MPCOptions
    from pmplan.control.tracking import Mismatch, TrackingOptions

    fields = _from_config(args.config) if args.config else {}
    cli = {
        "bandwidth": args.bandwidth,
        "damping": args.damping,
        "step": args.step,
        "q_tol": args.q_tol,
        "eta_tol": args.eta_tol,
        "payload": None if args.payload is None else args.payload / 100.0,
        "viscous": args.viscous,
        "coulomb": args.coulomb,
        "f_limit": args.f_limit,
    }
    fields.update({k: v for k, v in cli.items() if v is not None})
    cli_mpc = {
        "kick_mm": args.kick_mm,
        "kick_deg": args.kick_deg,
        "mpc_horizon": args.horizon,
        "mpc_sample_time": args.sample_time,
        "mpc_bandwidth": args.mpc_bandwidth,
    }
    fields.update({k: v for k, v in cli_mpc.items() if v is not None})
    if args.no_feedforward:
        fields["feedforward"] = False
    src = args.config or "options"
    checks = {
        "bandwidth": lambda v: v >= 0, "damping": lambda v: v > 0, "step": lambda v: v > 0,
        "q_tol": lambda v: v > 0, "eta_tol": lambda v: v > 0, "payload": lambda v: v > -1,
        "viscous": lambda v: v >= 0, "coulomb": lambda v: v >= 0,
        "coulomb_speed": lambda v: v > 0, "f_limit": lambda v: v > 0, "settle": lambda v: v >= 0,
        "mpc_horizon": lambda v: v >= 1, "mpc_sample_time": lambda v: v > 0,
        "mpc_bandwidth": lambda v: v > 0, "mpc_damping": lambda v: v >= 2**-0.5,
        "mpc_observer_gain": lambda v: 0 <= v <= 1,
    }  # fmt: skip
    for name, ok in checks.items():
        if name in fields and not ok(fields[name]):
            raise ConfigError(src, name, fields[name], "out of range")
    kick_mm, kick_deg = fields.pop("kick_mm", 0.0), fields.pop("kick_deg", 0.0)
    mpc_keys = {k: fields.pop(k) for k in list(fields) if k.startswith("mpc_")}
    mpc = None
    if args.mpc or mpc_keys:
        mpc = MPCOptions(**{k.removeprefix("mpc_"): v for k, v in mpc_keys.items()})
    mm = {k: fields.pop(k) for k in list(fields) if k in Mismatch.__dataclass_fields__}
    kick = (1e-3 * kick_mm, math.radians(kick_deg)) if kick_mm or kick_deg else None
    return TrackingOptions(mismatch=Mismatch(**mm), mpc=mpc, **fields), kick


def run(args: argparse.Namespace) -> int:
    from pmplan.control.solution import load_result
    from pmplan.control.tracking import (
        SAMPLE_TOL,
        compare,
        error_ratio,
        kick,
        mpc_ratio,
        track,
    )
    from pmplan.crosscheck import step_count
    from pmplan.io.csvfile import write_csv
    from pmplan.io.output import atomic_output_dir, check_output_dir
    from pmplan.io.provenance import write_summary
    from pmplan.plotting import plot_tracking, save_figure

    opts, kick_spec = options_from_args(args)
    out = check_output_dir(Path(args.out), args.force)
    result = load_result(args.result)
    if kick_spec is not None:
        kicked = dataclasses.replace(opts.mismatch, kick=kick(result.robot, *kick_spec))
        opts = opts.with_changes(mismatch=kicked)
    if opts.mpc is not None:
        h = result.duration / step_count(result.duration, opts.step)
        ratio = opts.mpc.sample_time / h
        if abs(ratio - round(ratio)) > SAMPLE_TOL * max(1.0, ratio) or round(ratio) < 1:
            raise ConfigError(
                args.config or "options", "sample_time", opts.mpc.sample_time,
                f"not a multiple of the engine step {h:g} s",
            )  # fmt: skip
    if args.no_compare or not opts.feedforward:
        label = "ff_pd" if opts.feedforward else "pd"
        runs = {label: track(result, opts, "feedforward + PD" if opts.feedforward else "PD alone")}
        if opts.mpc is not None:
            runs["mpc"] = track(result, opts, "MPC", controller="mpc")
    else:
        runs = compare(result, opts)
    ratio = error_ratio(runs)
    summary = {
        "result": str(args.result),
        "problem": result.name,
        "mismatch": opts.mismatch.describe(),
        "stated_errors": {"q_m": opts.q_tol, "eta_m_rad": opts.eta_tol},
        "engine_step_s": opts.step,
        "runs": {k: r.summary() for k, r in runs.items()},
        "ff_pd_over_pd_error_ratio": ratio,
    }
    if opts.mpc is not None:
        summary["mpc_over_ff_pd_error_ratio"] = mpc_ratio(runs)
    with atomic_output_dir(out, args.force) as tmp:
        for key, r in runs.items():
            write_csv(tmp / f"tracking_{key}.csv", r.columns())
            if r.mpc_steps is not None:
                write_csv(tmp / "mpc_steps.csv", r.mpc_steps)
        write_summary(
            tmp / "summary.json",
            summary,
            inputs={
                "solution": result.directory / "solution.npz",
                "robot": result.directory / "robot.toml",
                "config": args.config,
            },
            extra_versions=("exudyn",),
        )
        title = f"{result.name}: mismatch {opts.mismatch.describe()}"
        save_figure(plot_tracking(runs, title=title), tmp / "tracking.png")
    print(f"{result.name}: tracking in the engine, mismatch {opts.mismatch.describe()}")
    coords = result.robot.mechanism.eta
    for r in runs.values():
        eq, ee = r.q_error_max, r.eta_error_max
        etas = ", ".join(f"{c.name} {e:.3g} {c.unit}" for c, e in zip(coords, ee, strict=True))
        print(
            f"  {r.label}: max |q error| {eq.max():.3g} m, max |eta error| {etas}; platform "
            f"position {r.position_error_max.max():.3g} m, rotation "
            f"{r.rotation_error_max:.3g} rad"
        )
        if r.mpc is not None:
            st = r.mpc
            p50, p99, mx = (1e3 * st["step_time_s"][k] for k in ("p50", "p99", "max"))
            print(
                f"    MPC: {st['steps']} steps ({st['warm_steps']} warm-started QP, "
                f"{st['qp_steps']} DAQP, {st['qp_failed_steps']} not solved), "
                f"{st['saturated_steps']} saturated; step time p50 {p50:.3g} ms, "
                f"p99 {p99:.3g} ms, max {mx:.3g} ms"
            )
        for finding in r.findings:
            print(f"    finding: {finding}")
    if ratio:
        print(
            f"  feedforward + PD / PD alone: q error x{ratio['q_error']:.3g}, "
            f"eta error x{ratio['eta_error']:.3g}"
        )
    mr = summary.get("mpc_over_ff_pd_error_ratio")
    if mr:
        print(
            f"  MPC / feedforward + PD: q error x{mr['q_error']:.3g} (settled "
            f"x{mr['q_error_settled']:.3g}, RMS x{mr['q_error_rms']:.3g}), eta error "
            f"x{mr['eta_error']:.3g} (settled x{mr['eta_error_settled']:.3g}, RMS "
            f"x{mr['eta_error_rms']:.3g})"
        )
    files = [f"tracking_{k}.csv" for k in runs] + (["mpc_steps.csv"] if "mpc" in runs else [])
    print(f"wrote {out}/summary.json, tracking.png, " + ", ".join(files))
    return 0
