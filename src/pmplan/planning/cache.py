"""A small least-recently-used cache for the planner's compiled point functions.

Each entry holds a robot's compiled point function with its Jacobian and Hessian
(about 2-3 MB for the paper robot), keyed by the sha256 of the functions it was built
from: a planner reused for one robot hits its entry; a design study that plans for
thousands of robots keeps at most ``maxsize`` of them instead of growing by one entry
per design.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Callable
from typing import Generic, TypeVar

__all__ = ["LRUCache", "digest"]

V = TypeVar("V")


def digest(*parts: str) -> str:
    """sha256 (hex) of the parts (serialized Functions, flags): a short cache key."""
    h = hashlib.sha256()
    for p in parts:
        h.update(p.encode("utf-8", "surrogateescape"))
        h.update(b"\0")
    return h.hexdigest()


class LRUCache(Generic[V]):
    """At most ``maxsize`` values by key; the least recently used is evicted first.

    ``get_or_build(key, build)`` returns the cached value (a hit, which makes it the
    most recent) or ``build()``'s, stored. ``hits`` and ``misses`` count the calls.
    """

    def __init__(self, maxsize: int) -> None:
        if maxsize < 1:
            raise ValueError(f"maxsize must be >= 1, got {maxsize}")
        self.maxsize = maxsize
        self.hits = 0
        self.misses = 0
        self._data: OrderedDict[str, V] = OrderedDict()

    def __len__(self) -> int:
        return len(self._data)

    def __contains__(self, key: str) -> bool:
        return key in self._data

    def get_or_build(self, key: str, build: Callable[[], V]) -> V:
        """The value for key, built (and stored, evicting the oldest) on a miss."""
        if key in self._data:
            self.hits += 1
            self._data.move_to_end(key)
            return self._data[key]
        self.misses += 1
        value = build()
        self._data[key] = value
        while len(self._data) > self.maxsize:
            self._data.popitem(last=False)
        return value

    def clear(self) -> None:
        """Drop every entry (the counters are kept)."""
        self._data.clear()
