"""The study's table on disk: rows stream to Parquet parts, the parts are the checkpoint.

``PartWriter`` writes each batch of finished rows to ``DIR/parts/part-NNNNN.parquet``
(under a temporary name, then renamed: a killed run leaves only whole parts);
``read_parts`` reads them back (the designs a resumed run skips); ``consolidate`` gives the
whole table sorted by design_id (one row per design).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from pmplan.design.columns import table_columns
from pmplan.design.study import Study

__all__ = ["PartWriter", "consolidate", "read_parts", "schema", "write_table"]

PARTS = "parts"


def schema(study: Study) -> pa.Schema:
    """design_id int64, status and reason strings, every other column float64."""
    types = {"design_id": pa.int64(), "status": pa.string(), "reason": pa.string()}
    return pa.schema([(c, types.get(c, pa.float64())) for c in table_columns(study)])


class PartWriter:
    """Appends batches of rows to ``out/parts`` as numbered Parquet files."""

    def __init__(self, out: Path, study: Study):
        self.dir = Path(out) / PARTS
        self.dir.mkdir(parents=True, exist_ok=True)
        self.schema = schema(study)
        done = [int(p.stem.split("-")[1]) for p in self.dir.glob("part-*.parquet")]
        self.next = max(done, default=-1) + 1

    def write(self, rows: list[dict[str, Any]]) -> None:
        """Write rows (dicts with every column) as one part; nothing for no rows."""
        if not rows:
            return
        table = pa.Table.from_pylist(rows, schema=self.schema)
        final = self.dir / f"part-{self.next:05d}.parquet"
        tmp = self.dir / f".{final.name}.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, final)
        self.next += 1


def read_parts(out: Path, study: Study) -> pa.Table:
    """Every row written so far (possibly with repeats), in the study's schema."""
    files = sorted((Path(out) / PARTS).glob("part-*.parquet"))
    sch = schema(study)
    if not files:
        return sch.empty_table()
    return pa.concat_tables([pq.read_table(f, schema=sch) for f in files])


def consolidate(out: Path, study: Study) -> pa.Table:
    """The table: one row per design (the first written), sorted by design_id."""
    table = read_parts(out, study)
    ids = table.column("design_id").to_pylist()
    first: dict[int, int] = {}
    for i, d in enumerate(ids):
        first.setdefault(d, i)
    keep = sorted(first.values(), key=lambda i: ids[i])
    return table.take(pa.array(keep, type=pa.int64()))


def write_table(table: pa.Table, out: Path) -> None:
    """designs.parquet and designs.csv into ``out`` (each written, then renamed)."""
    import pyarrow.csv as pcsv

    for name, writer in (
        ("designs.parquet", lambda t, p: pq.write_table(t, p)),
        ("designs.csv", lambda t, p: pcsv.write_csv(t, p)),
    ):
        tmp = Path(out) / f".{name}.tmp"
        writer(table, str(tmp))
        os.replace(tmp, Path(out) / name)
