"""Shared by the notebooks/make_*.py scripts: write CELLS as a notebook without outputs."""

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook


def write_notebook(cells: list[tuple[str, str]], out: Path) -> None:
    """cells: ("md" | "code", source) pairs; out: the .ipynb path (python3 kernel)."""
    nb = new_notebook()
    nb.cells = [new_markdown_cell(src) if kind == "md" else new_code_cell(src) for kind, src in cells]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, out)
    print(f"wrote {out}")
