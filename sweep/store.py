"""The result store of a sweep: one labelled N-d dataset (xarray) held as Zarr in ``DIR``, plus CSV.

The dataset is created full at the start (every variable NaN, ``status`` 0 = not computed) and
held in the client's memory; each finished point goes into it at its index as it arrives
(``status`` 1 = done, 2 = failed with its ``error`` text) and the changed variables are written to
Zarr in blocks, whole arrays at a time (:meth:`PointStore.flush`: at most every ``flush_interval``
seconds, and at the end or on an interruption), ``status`` last, so a point is marked stored on disk
only after its values are. Only the client process writes (one writer; a lock file ``DIR/.lock``
keeps a second sweep out). Rerunning the same sweep on ``DIR`` computes only the points whose
status is 0; a point already stored is never written again (a client killed outright loses at most
the points of its last ``flush_interval``: they are still status 0 on disk and are computed on the
rerun, never stored twice). The attributes hold the sweep's identity (case, scenario, FMU token,
grid, ...): a folder holding another sweep is refused.
"""
from __future__ import annotations

import json
import os
import time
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
    ``extra_coords``: coordinates of the extra dims (name -> (values, unit)); ``flush_interval``
    [s]: the longest time a written point stays in memory only (0: every point is flushed at once)."""

    def __init__(self, path, coords: dict, variables: dict, attrs: dict, identity: dict, extra_coords=None,
                 flush_interval: float = 2.0):
        xr, zarr = require("xarray", "zarr")
        self.path, self.dims = Path(path), tuple(coords)
        self.shape = tuple(len(v) for v, _ in coords.values())
        ident = json.dumps(identity, sort_keys=True)
        if (self.path / "zarr.json").is_file() or (self.path / ".zgroup").is_file():
            with xr.open_zarr(self.path, consolidated=False, chunks=None) as old:  # numpy, not Dask
                if old.attrs.get("identity") != ident:
                    raise CaseError("--out", str(self.path.parent), f"a new folder or one holding the same sweep "
                                    f"(it holds {old.attrs.get('identity')}; this sweep is {ident})")
                ds = old.load()  # the one read of the store; later reads are from memory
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
            ds["error"] = ds["error"].astype(np.dtypes.StringDType())  # as read back from Zarr
        self.group = zarr.open_group(self.path, mode="r+")
        self.ds = ds
        self.status = self.ds["status"].data
        self.flush_interval = float(flush_interval)
        self._dirty: set[str] = set()
        self._flushed = time.monotonic()

    def pending(self) -> list[tuple[int, ...]]:
        """Indices of the points not yet stored, in C order."""
        return [tuple(int(i) for i in ix) for ix in np.argwhere(self.status == PENDING)]

    def write(self, index: tuple[int, ...], values: dict, error: str = "") -> bool:
        """Store one point (``values``: name -> float or array over the extra dims); a point
        already stored is left as it is (returns False). Written to Zarr by the next
        :meth:`flush`, which this call makes when ``flush_interval`` has passed since the last."""
        if self.status[index] != PENDING:
            return False
        for name, v in values.items():
            self.ds[name].data[index] = v
            self._dirty.add(name)
        if error:
            self.ds["error"].data[index] = error[:ERROR_CHARS]
            self._dirty.add("error")
        self.status[index] = FAILED if error else DONE
        self._dirty.add("status")
        if time.monotonic() - self._flushed >= self.flush_interval:
            self.flush()
        return True

    def flush(self) -> None:
        """Write the variables changed since the last flush to Zarr, whole arrays, ``status`` last."""
        for name in sorted(self._dirty - {"status"}) + ["status"] * ("status" in self._dirty):
            self.group[name][...] = self.ds[name].data
        self._dirty.clear()
        self._flushed = time.monotonic()

    def dataset(self):
        """The dataset as stored (a copy of the client's; equal to the Zarr store after :meth:`flush`)."""
        return self.ds.copy(deep=True)

    def write_csv(self, path) -> Path:
        """One row per point (and per extra index), the grid coordinates first."""
        ds = self.ds.drop_vars("error")
        df = ds.to_dataframe().reset_index()
        err = self.ds["error"].to_dataframe().reset_index()
        df = df.merge(err, on=list(self.dims), how="left")
        df.to_csv(path, index=False)
        return Path(path)
