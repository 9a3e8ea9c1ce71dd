"""File formats of a DmeMap: NPZ (save_dme_map, load_dme_map) and CSV tables."""

from __future__ import annotations

import csv
import os
from collections.abc import Iterable, Sequence

import numpy as np

from pmplan.analysis.dme.batch import STATUS_NAMES, STATUS_OK, STATUS_UNREACHABLE
from pmplan.analysis.dme.maps import DmeMap

__all__ = ["NPZ_KEYS", "load_dme_map", "save_dme_map", "write_global_csv", "write_map_csv"]

#: A file path as the writers and readers take it.
PathLike = str | os.PathLike[str]

#: Keys of the NPZ file written by save_dme_map (SI units, arrays as in DmeMap).
NPZ_KEYS = (
    "z",
    "theta",
    "phi",
    "w_T",
    "w_R",
    "status",
    "w_GT",
    "w_GR",
    "w_G_valid",
    "valid_fraction",
    "det_Jq",
    "w_R_proj",
    "w_GR_proj",
)


def save_dme_map(path: PathLike, m: DmeMap) -> None:
    """Write a DmeMap as NPZ.

    Keys: z (nz,) [m], theta (nt,), phi (np,) [rad]; w_T, w_R (nz, nt, np) [-] (0 where
    status != 0: no value); status (nz, nt, np) int8 (0 ok, 1 unreachable, 2 singular,
    3 beyond a singularity); w_GT, w_GR (nz,) [-] (0 where w_G_valid is False);
    w_G_valid (nz,) bool; valid_fraction (nz,) [-]; det_Jq (nz, nt, np) [m^2/rad^2]
    (0 where unreachable); w_R_proj (nz, nt, np), w_GR_proj (nz,) [-] (as w_R, w_GR; see
    DmeMap); robot (str).
    """
    np.savez_compressed(
        path,
        z=m.z,
        theta=m.theta,
        phi=m.phi,
        w_T=m.w_T.filled(0.0),
        w_R=m.w_R.filled(0.0),
        status=m.status,
        w_GT=m.w_GT.filled(0.0),
        w_GR=m.w_GR.filled(0.0),
        w_G_valid=~np.ma.getmaskarray(m.w_GT),
        valid_fraction=m.valid_fraction,
        det_Jq=np.zeros(m.status.shape) if m.det_Jq is None else m.det_Jq.filled(0.0),
        w_R_proj=np.zeros(m.status.shape) if m.w_R_proj is None else m.w_R_proj.filled(0.0),
        w_GR_proj=np.zeros(m.z.shape) if m.w_GR_proj is None else m.w_GR_proj.filled(0.0),
        robot=np.array(m.robot),
    )


def load_dme_map(path: PathLike) -> DmeMap:
    """Read an NPZ written by save_dme_map back into a DmeMap (masks restored)."""
    with np.load(path) as d:
        status = d["status"]
        mask = status != STATUS_OK
        gmask = ~d["w_G_valid"]
        return DmeMap(
            z=d["z"],
            theta=d["theta"],
            phi=d["phi"],
            w_T=np.ma.MaskedArray(d["w_T"], mask=mask),
            w_R=np.ma.MaskedArray(d["w_R"], mask=mask),
            status=status,
            w_GT=np.ma.MaskedArray(d["w_GT"], mask=gmask),
            w_GR=np.ma.MaskedArray(d["w_GR"], mask=gmask),
            valid_fraction=d["valid_fraction"],
            det_Jq=np.ma.MaskedArray(d["det_Jq"], mask=status == STATUS_UNREACHABLE),
            w_R_proj=np.ma.MaskedArray(d["w_R_proj"], mask=mask),
            w_GR_proj=np.ma.MaskedArray(d["w_GR_proj"], mask=gmask),
            robot=str(d["robot"]),
        )


def _write_rows(path: PathLike, header: list[str], rows: Iterable[Sequence[str]]) -> None:
    """Write a CSV file: one header row, then rows of already formatted cells."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def _cell(v: float, k: bool) -> str:
    """The exact decimal of v (repr), or an empty cell where k is False (no value)."""
    return repr(float(v)) if k else ""


def write_map_csv(path: PathLike, m: DmeMap) -> None:
    """CSV of every grid point: z [m], theta, phi [rad], status (ok / unreachable /
    singular / beyond_singularity), w_T, w_R [-] (empty cells where status is not ok)."""
    Z, TH, PH = np.meshgrid(m.z, m.theta, m.phi, indexing="ij")
    ok = (m.status == STATUS_OK).ravel()
    rows = (
        (
            repr(float(z)),
            repr(float(t)),
            repr(float(p)),
            STATUS_NAMES[int(st)],
            _cell(a, k),
            _cell(b, k),
        )
        for z, t, p, st, a, b, k in zip(
            Z.ravel(),
            TH.ravel(),
            PH.ravel(),
            m.status.ravel(),
            m.w_T.data.ravel(),
            m.w_R.data.ravel(),
            ok,
            strict=True,
        )
    )
    _write_rows(path, ["z", "theta", "phi", "status", "w_T", "w_R"], rows)


def write_global_csv(path: PathLike, m: DmeMap) -> None:
    """CSV per height: z [m], w_GT, w_GR [-] (empty where no point of the square is valid),
    valid_fraction [-] (valid share of the (theta, phi) square)."""
    has = ~np.ma.getmaskarray(m.w_GT)
    rows = (
        (repr(float(z)), _cell(a, k), _cell(b, k), repr(float(v)))
        for z, a, b, v, k in zip(m.z, m.w_GT.data, m.w_GR.data, m.valid_fraction, has, strict=True)
    )
    _write_rows(path, ["z", "w_GT", "w_GR", "valid_fraction"], rows)
