"""Running the pmplan command line in-process and checking the error promise.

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
