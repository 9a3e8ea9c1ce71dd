"""Named layouts of the NLP's decision vector and constraint vector.

Addressing a decision vector by position invites off-by-one bugs (issue 11: the
peak's guess was once written inside the lifted block). Every block is named once,
with its shape and meaning; guesses, bounds, scaling and warm starts are written
through ``put`` / read through ``get`` by name. Blocks are stored column-major
(Fortran order), so a block of shape (rows, cols) keeps each column contiguous:
per-interval columns follow each other in stage order.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class Block:
    """One named block: rows x cols entries starting at ``start``; doc: what it holds."""

    name: str
    rows: int
    cols: int
    start: int
    doc: str

    @property
    def size(self) -> int:
        """Number of entries."""
        return self.rows * self.cols

    @property
    def slice(self) -> slice:
        """Where the block lies in the vector."""
        return slice(self.start, self.start + self.size)


class Layout:
    """An ordered set of named blocks laid end to end in one vector."""

    def __init__(self) -> None:
        self._blocks: dict[str, Block] = {}
        self.size = 0

    def add(self, name: str, rows: int, cols: int = 1, doc: str = "") -> Block:
        """Append a block of shape (rows, cols); names are unique."""
        if name in self._blocks:
            raise ValueError(f"block {name!r} is already in the layout")
        block = Block(name, int(rows), int(cols), self.size, doc)
        self._blocks[name] = block
        self.size += block.size
        return block

    def __contains__(self, name: object) -> bool:
        return name in self._blocks

    def __iter__(self) -> Iterator[Block]:
        return iter(self._blocks.values())

    def __getitem__(self, name: str) -> Block:
        return self._blocks[name]

    @property
    def names(self) -> list[str]:
        """Block names in vector order."""
        return list(self._blocks)

    def vector(self, fill: float = 0.0) -> np.ndarray:
        """A new vector (size,) filled with ``fill``."""
        return np.full(self.size, float(fill))

    def put(self, vec: np.ndarray, name: str, value: ArrayLike) -> None:
        """Write ``value`` (broadcast to the block's shape) into block ``name`` of vec."""
        b = self._blocks[name]
        arr = np.broadcast_to(np.asarray(value, float), (b.rows, b.cols))
        vec[b.slice] = arr.ravel(order="F")

    def get(self, vec: ArrayLike, name: str) -> np.ndarray:
        """Block ``name`` of vec as an array (rows, cols)."""
        b = self._blocks[name]
        return np.asarray(vec, float).ravel()[b.slice].reshape(b.rows, b.cols, order="F")

    def view(self, w: ca.MX, name: str) -> ca.MX:
        """Block ``name`` of the symbolic vector w, reshaped to (rows, cols)."""
        b = self._blocks[name]
        return ca.reshape(w[b.start : b.start + b.size], b.rows, b.cols)


class Constraints:
    """lo <= g <= hi, appended block by block under a name (a ``Layout`` of g)."""

    def __init__(self) -> None:
        self.layout = Layout()
        self._exprs: list[ca.MX] = []
        self._lo: list[np.ndarray] = []
        self._hi: list[np.ndarray] = []

    def add(self, name: str, expr: ca.MX, lo: ArrayLike, hi: ArrayLike, doc: str = "") -> None:
        """Append lo <= expr <= hi (lo, hi broadcast against expr's shape) as block ``name``."""
        shape = (int(expr.shape[0]), int(expr.shape[1]))
        self.layout.add(name, shape[0], shape[1], doc)
        self._exprs.append(ca.vec(expr))
        self._lo.append(np.broadcast_to(np.asarray(lo, float), shape).ravel(order="F"))
        self._hi.append(np.broadcast_to(np.asarray(hi, float), shape).ravel(order="F"))

    def g(self) -> ca.MX:
        """All constraints stacked (size,)."""
        return ca.vertcat(*self._exprs) if self._exprs else ca.MX.zeros(0)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lbg, ubg), each (size,)."""
        if not self._lo:
            return np.zeros(0), np.zeros(0)
        return np.concatenate(self._lo), np.concatenate(self._hi)

    def equalities(self) -> list[str]:
        """Names of the blocks whose every row is an equality (lo == hi)."""
        lo, hi = self.bounds()
        return [b.name for b in self.layout if np.all(lo[b.slice] == hi[b.slice])]
