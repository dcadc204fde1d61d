"""The result store of a sweep: one labelled N-d dataset (xarray) held as Zarr in ``DIR``, plus CSV.

The dataset is created full at the start (every variable NaN, ``status`` 0 = not computed) and each
finished point is written into it at its index as soon as it arrives (``status`` 1 = done, 2 =
failed with its ``error`` text), by the client process only (one writer; a lock file ``DIR/.lock``
keeps a second sweep out). Rerunning the same sweep on ``DIR`` computes only the points whose
status is 0; a point already stored is never written again. The attributes hold the sweep's
identity (case, scenario, FMU token, grid, ...): a folder holding another sweep is refused.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from drillstring.model.errors import CaseError

PENDING, DONE, FAILED = 0, 1, 2
ERROR_CHARS = 2000  # error texts are cut to this length in the store (variable-length UTF-8)


def require(*modules: str):
    """Import the optional sweep dependencies; a one-line message when one is missing."""
    import importlib
    out = []
    for m in modules:
        try:
            out.append(importlib.import_module(m))
        except ImportError:
            raise CaseError("sweep", f"module {m} missing",
                            "the sweep extra installed: pip install 'drillstring[sweep]'") from None
    return out


class Lock:
    """``DIR/.lock`` holding the writer's pid; a stale lock (dead pid) is taken over."""

    def __init__(self, folder: Path):
        self.path = Path(folder) / ".lock"

    def __enter__(self):
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                try:
                    pid = int(self.path.read_text() or 0)
                    os.kill(pid, 0)
                except (ValueError, ProcessLookupError, FileNotFoundError):
                    self.path.unlink(missing_ok=True)  # stale: its writer is gone
                    continue
                except PermissionError:
                    pass
                raise CaseError("--out", str(self.path.parent), f"a folder no other sweep is writing to "
                                f"(process {pid} holds {self.path.name})") from None
            os.write(fd, str(os.getpid()).encode())
            os.close(fd)
            return self
        raise CaseError("--out", str(self.path.parent), "a folder whose lock can be taken")

    def __exit__(self, *exc):
        self.path.unlink(missing_ok=True)


class PointStore:
    """A Zarr store ``path`` with grid dims ``coords`` (name -> (values, unit)), per-point
    variables ``variables`` (name -> (unit, description, extra dims ``((name, size), ...)``)),
    ``status`` and ``error``; ``attrs`` (with ``identity``: the keys a resumed sweep must match);
    ``extra_coords``: coordinates of the extra dims (name -> (values, unit))."""

    def __init__(self, path, coords: dict, variables: dict, attrs: dict, identity: dict, extra_coords=None):
        xr, zarr = require("xarray", "zarr")
        self.path, self.dims = Path(path), tuple(coords)
        self.shape = tuple(len(v) for v, _ in coords.values())
        ident = json.dumps(identity, sort_keys=True)
        if (self.path / "zarr.json").is_file() or (self.path / ".zgroup").is_file():
            old = xr.open_zarr(self.path, consolidated=False)
            if old.attrs.get("identity") != ident:
                raise CaseError("--out", str(self.path.parent), f"a new folder or one holding the same sweep "
                                f"(it holds {old.attrs.get('identity')}; this sweep is {ident})")
            old.close()
        else:
            data = {"status": (self.dims, np.zeros(self.shape, np.int8),
                               {"description": "0: not computed, 1: done, 2: failed (see error)"}),
                    "error": (self.dims, np.full(self.shape, "", dtype=object),
                              {"description": "error text of a failed point"})}
            for name, (unit, desc, extra) in variables.items():
                dims = self.dims + tuple(d for d, _ in extra)
                shape = self.shape + tuple(n for _, n in extra)
                data[name] = (dims, np.full(shape, np.nan), {"units": unit, "description": desc})
            all_coords = {k: (k, np.asarray(v, float), {"units": u}) for k, (v, u) in coords.items()}
            all_coords.update({k: (k, np.asarray(v), {"units": u}) for k, (v, u) in (extra_coords or {}).items()})
            ds = xr.Dataset(data, coords=all_coords,
                            attrs={**attrs, "identity": ident})
            tmp = self.path.with_name(self.path.name + ".tmp")
            ds.to_zarr(tmp, mode="w", consolidated=False, zarr_format=3)
            tmp.rename(self.path)
        self.group = zarr.open_group(self.path, mode="r+")
        self.status = np.asarray(self.group["status"][...])

    def pending(self) -> list[tuple[int, ...]]:
        """Indices of the points not yet stored, in C order."""
        return [tuple(int(i) for i in ix) for ix in np.argwhere(self.status == PENDING)]

    def write(self, index: tuple[int, ...], values: dict, error: str = "") -> bool:
        """Store one point (``values``: name -> float or array over the extra dims); a point
        already stored is left as it is (returns False)."""
        if self.status[index] != PENDING:
            return False
        for name, v in values.items():
            self.group[name][index] = v
        if error:
            self.group["error"][index] = error[:ERROR_CHARS]
        st = FAILED if error else DONE
        self.group["status"][index] = st
        self.status[index] = st
        return True

    def dataset(self):
        """The stored dataset (loaded)."""
        import xarray as xr
        with xr.open_zarr(self.path, consolidated=False) as ds:
            return ds.load()

    def write_csv(self, path) -> Path:
        """One row per point (and per extra index), the grid coordinates first."""
        ds = self.dataset().drop_vars("error")
        df = ds.to_dataframe().reset_index()
        err = self.dataset()["error"].to_dataframe().reset_index()
        df = df.merge(err, on=list(self.dims), how="left")
        df.to_csv(path, index=False)
        return Path(path)
