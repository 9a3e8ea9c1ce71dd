"""A saved result that is corrupted or mismatched loads as one ConfigError naming the
file and the key (issue 14's load_result under issue 12's promise), exit 2 from
``pmplan export`` and ``pmplan track``: named regression tests, one per class.

The reference is the intact result solved here: each case damages one copy of it.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from cli_run import run
from solved import MIN_FORCE, solve_to

import pmplan
from pmplan.control.solution import ROBOT_FILE, SOLUTION_FILE
from pmplan.errors import ConfigError
from pmplan.io.csvfile import read_csv, write_csv
from pmplan.model.presets import preset_path


@pytest.fixture(scope="module")
def intact(tmp_path_factory) -> Path:
    return solve_to(tmp_path_factory.mktemp("intact"), MIN_FORCE)


def npz_entries(d: Path) -> dict[str, np.ndarray]:
    with np.load(d / SOLUTION_FILE, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def rewrite_npz(d: Path, change: Callable[[dict[str, np.ndarray]], None]) -> None:
    data = npz_entries(d)
    change(data)
    np.savez(d / SOLUTION_FILE, **data)


def _truncate(d: Path) -> None:
    raw = (d / SOLUTION_FILE).read_bytes()
    (d / SOLUTION_FILE).write_bytes(raw[: len(raw) // 2])


def _set(key: str, value: object) -> Callable[[Path], None]:
    def change(d: Path) -> None:
        rewrite_npz(d, lambda data: data.__setitem__(key, np.asarray(value)))

    return change


def _drop(key: str) -> Callable[[Path], None]:
    return lambda d: rewrite_npz(d, lambda data: data.pop(key))


def _nan_in_X(d: Path) -> None:
    def change(data: dict[str, np.ndarray]) -> None:
        data["X"] = data["X"].copy()
        data["X"][4, 2, 1] = np.nan

    rewrite_npz(d, change)


def _short_X(d: Path) -> None:
    rewrite_npz(d, lambda data: data.__setitem__("X", data["X"][:, :, :-1]))


def _another_robot(d: Path) -> None:
    shutil.copyfile(preset_path("physical"), d / ROBOT_FILE)


def _another_robot_unrecorded(d: Path) -> None:
    """Another robot, and no sha256 recorded anywhere: found by its forces alone."""
    _another_robot(d)
    rewrite_npz(d, lambda data: data.pop("robot_sha256"))
    summary = json.loads((d / "summary.json").read_text())
    summary.pop("provenance")
    (d / "summary.json").write_text(json.dumps(summary))


def _another_motion(d: Path) -> None:
    table = read_csv(d / "trajectory.csv")
    table["z"] = table["z"] + 1e-4
    write_csv(d / "trajectory.csv", table)


def _bad_summary(d: Path) -> None:
    text = (d / "summary.json").read_text()
    (d / "summary.json").write_text(text[: len(text) // 2])


#: case -> (damage, the file and the key the error must name)
CASES: dict[str, tuple[Callable[[Path], None], str, str]] = {
    "truncated_npz": (_truncate, SOLUTION_FILE, "'<file>'"),
    "missing_X": (_drop("X"), SOLUTION_FILE, "'X'"),
    "missing_to_eta": (_drop("to_eta"), SOLUTION_FILE, "'to_eta'"),
    "X_wrong_shape": (_short_X, SOLUTION_FILE, "'X'"),
    "X_nan": (_nan_in_X, SOLUTION_FILE, "'X'"),
    "T_negative": (_set("T", -0.5), SOLUTION_FILE, "'T'"),
    "T_inf": (_set("T", np.inf), SOLUTION_FILE, "'T'"),
    "tau_string": (_set("tau", "0.0 0.5 1.0"), SOLUTION_FILE, "'tau'"),
    "X_end_wrong_shape": (_set("X_end", np.zeros(3)), SOLUTION_FILE, "'X_end'"),
    "to_eta_garbage": (_set("to_eta", "not a function"), SOLUTION_FILE, "'to_eta'"),
    "another_robot": (_another_robot, ROBOT_FILE, "'sha256'"),
    "another_robot_unrecorded": (_another_robot_unrecorded, "trajectory.csv", "'f1'"),
    "another_motion": (_another_motion, "trajectory.csv", "'z'"),
    "summary_not_json": (_bad_summary, "summary.json", "'<file>'"),
}


@pytest.fixture
def damaged(intact, tmp_path, request) -> tuple[Path, str, str]:
    damage, file, key = CASES[request.param]
    d = tmp_path / "result"
    shutil.copytree(intact, d)
    damage(d)
    return d, file, key


def test_the_intact_result_loads(intact):
    res = pmplan.load_result(intact)
    assert res.duration == pytest.approx(0.5, rel=1e-12), f"T = {res.duration}"


@pytest.mark.parametrize("damaged", sorted(CASES), indirect=True)
def test_load_result_names_file_and_key(damaged):
    d, file, key = damaged
    with pytest.raises(ConfigError) as info:
        pmplan.load_result(d)
    msg = str(info.value)
    assert "\n" not in msg, f"not one line: {msg!r}"
    assert str(d / file) in msg, f"the file {file} is not named: {msg}"
    assert f"key {key}" in msg, f"the key {key} is not named: {msg}"


@pytest.mark.parametrize("damaged", ["truncated_npz", "X_nan", "another_robot"], indirect=True)
@pytest.mark.parametrize("command", ["export", "track"])
def test_export_and_track_exit_2(damaged, command, tmp_path, capsys):
    d, file, _ = damaged
    out = tmp_path / ("sp.csv" if command == "export" else "track")
    r = run([command, d, "--out", out], capsys).check(bad_input=True)
    assert str(d / file) in r.err, f"pmplan {command}: the file {file} is not named: {r.err}"
    assert not out.exists(), f"pmplan {command} wrote {out} from a damaged result"
