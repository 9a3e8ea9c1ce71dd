"""Issue 12's test helpers: fixtures, and running the pmplan command line in-process
while checking the error promise.

``run(argv, capsys)`` returns a ``Run`` (status, stdout, stderr lines); ``Run.check``
asserts what every run must satisfy: no traceback, no internal error, no line on
stderr that is not pmplan's own (a CasADi or IPOPT warning), one error line when the
status is not 0.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import pytest

from pmplan.cli import main
from pmplan.errors import ConfigError
from pmplan.model.presets import preset_path
from pmplan.planning.problem_file import load_problem

#: Statuses of the documented kinds: success, failed solve, bad input, interrupt.
STATUSES = (0, 1, 2, 130)


@dataclass
class Run:
    argv: list[str]
    status: int
    out: str
    err: str

    @property
    def error_lines(self) -> list[str]:
        """stderr lines other than pmplan's warnings."""
        return [ln for ln in self.err.splitlines() if not ln.startswith("pmplan: warning:")]

    def check(self, bad_input: bool | None = None) -> Run:
        """Assert the promise (module docstring); bad_input True: the status must be 2."""
        what = f"pmplan {' '.join(self.argv)}"
        assert self.status in STATUSES, f"{what}: status {self.status}\n{self.err}"
        assert "Traceback" not in self.err + self.out, f"{what}: a traceback\n{self.err}"
        assert "internal error" not in self.err, f"{what}: {self.err}"
        for line in self.error_lines:
            assert line.startswith("pmplan"), f"{what}: a foreign line on stderr: {line!r}"
        if self.status != 0:
            assert len(self.error_lines) == 1, f"{what}: not one error line:\n{self.err}"
        if bad_input:
            assert self.status == 2, f"{what}: bad input gave status {self.status}\n{self.err}"
        return self


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> Run:
    """Run ``pmplan argv`` in-process (its output captured)."""
    capsys.readouterr()
    status = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return Run([str(a) for a in argv], status, cap.out, cap.err)


def _refuse_constant(name: str) -> float:
    raise AssertionError(f"summary.json holds {name}: not JSON")


def check_result_dir(out: Path) -> dict:
    """Assert a result directory is complete and finite; its summary.json (strict JSON)."""
    summary = json.loads((out / "summary.json").read_text(), parse_constant=_refuse_constant)
    for csv in out.glob("*.csv"):
        for line in csv.read_text().splitlines()[1:]:
            for v in line.split(","):
                assert math.isfinite(float(v)), f"{csv.name}: non-finite value {v}"
    return summary


def leftovers(parent: Path) -> list[str]:
    """Temporary or old directories a run left behind in ``parent``."""
    return sorted(p.name for p in parent.glob(".*") if ".tmp-" in p.name or ".old-" in p.name)


# ---- fixtures -------------------------------------------------------------------------

ROBOT = preset_path("paper")
PAPER_ROBOT_TEXT = ROBOT.read_text()

PROBLEM = """robot = "paper"
[horizon]
duration = 0.5
[start]
eta = [0.020, -0.17, -0.17]
[end]
eta = [0.080, 0.17, 0.17]
[objective]
force_l2 = 1.0
[transcription]
intervals = 4
[ipopt]
max_iter = 3
"""

PATH_PROBLEM = """robot = "paper"
[path]
waypoints = [[0.020, -0.17, -0.17], [0.080, 0.17, 0.17]]
gridpoints = 50
[horizon]
duration = "free"
upper = 2.0
guess = 0.3
[objective]
time = 1.0
[limits]
f_max = 300.0
"""

CSV = "t,z,theta,phi\n0.0,0.05,0.0,0.0\n0.5,0.06,0.01,0.01\n1.0,0.05,0.0,0.0\n"


def write(tmp_path: Path, name: str, text: str | bytes) -> Path:
    p = tmp_path / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return p


def config_error(path: Path, key: str | None = None) -> ConfigError:
    """The ConfigError of loading a problem file; asserts it names the file (and key)."""
    with pytest.raises(ConfigError) as info:
        load_problem(path)
    msg = str(info.value)
    assert str(path) in msg, msg
    if key is not None:
        assert f"'{key}'" in msg, f"expected key {key!r} in: {msg}"
    assert "\n" not in msg, msg
    return info.value
