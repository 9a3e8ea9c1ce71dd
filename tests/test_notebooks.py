"""Execute every notebooks/*.ipynb (nbclient, MPLBACKEND=Agg, cwd notebooks/)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import nbclient
import nbformat
import pytest

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOK_FILES = sorted(NOTEBOOKS.glob("*.ipynb"))
#: Seconds allowed per cell.
CELL_TIMEOUT = 120
KERNEL = "python3"


def _ensure_kernel() -> str:
    """The python3 kernelspec of this interpreter (installed into sys.prefix if missing)."""
    from jupyter_client.kernelspec import KernelSpecManager

    specs = KernelSpecManager().find_kernel_specs()
    if KERNEL not in specs:
        subprocess.run(
            [sys.executable, "-m", "ipykernel", "install", "--sys-prefix"],
            check=True,
            capture_output=True,
        )
    spec = KernelSpecManager().get_kernel_spec(KERNEL)
    return spec.argv[0]


@pytest.mark.parametrize("path", NOTEBOOK_FILES, ids=[p.name for p in NOTEBOOK_FILES])
def test_notebook_runs(path, monkeypatch):
    kernel_python = _ensure_kernel()
    monkeypatch.setenv("MPLBACKEND", "Agg")
    # the kernel must import this checkout's pmplan, whatever python the spec names
    src = str(Path(__file__).resolve().parents[1] / "src")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([src, os.environ.get("PYTHONPATH", "")]))
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert not cell.get("outputs"), f"{path.name}: committed with outputs (strip them)"
    client = nbclient.NotebookClient(
        nb,
        timeout=CELL_TIMEOUT,
        kernel_name=KERNEL,
        resources={"metadata": {"path": str(NOTEBOOKS)}},
    )
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as exc:
        pytest.fail(f"{path.name} failed (kernel {kernel_python}):\n{exc}")
