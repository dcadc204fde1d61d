"""Sweeps on Dask (drillstring.sweep): a 2 x 2 rpm x WOB map of the lumped test string on a
LocalCluster and on a real `dask scheduler` with two `dask worker` processes, resume after an
interruption, a failing point recorded without stopping the sweep, bad grids, and the Campbell
sweep along the drilled depth.

The reference for the metrics is the ordinary run path: `run_cosim` of the same point written to
MCAP, read back and reduced here with numpy (independent of drillstring.sweep.metrics)."""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time
from pathlib import Path

import distributed  # noqa: F401  (the test extra installs it: a missing one fails here, not skipped)
import numpy as np
import pytest
import xarray as xr

from drillstring.cli.main import main
from drillstring.cosim.mcap_read import read_log
from drillstring.cosim.run import run_cosim
from drillstring.cosim.scenario import parse_scenario
from drillstring.fmu.export import package_fmu
from drillstring.fmu.validation.lumped import lumped_string
from drillstring.model.errors import CaseError
from drillstring.sweep.engine import dask_client, drive, point_scenario, run_point, run_sweep, worker_fmu_path
from drillstring.sweep.grid import parse_grid
from drillstring.sweep.metrics import METRICS
from drillstring.sweep.store import DONE, FAILED, PointStore

BASE = {"name": "sweep-test", "duration": "2 s", "step": "5 ms", "output": {"topics": ["bit", "surface", "hook"]}}
GRID = ["rpm=40:70:2", "wob=30kN,60kN"]


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    return package_fmu(lumped_string(), tmp_path_factory.mktemp("lumped") / "lumped.fmu", 2)


@pytest.fixture(scope="module")
def client():
    with dask_client(1, processes=False) as c:
        yield c


@pytest.fixture(scope="module")
def local_map(fmu, client, tmp_path_factory):
    out = tmp_path_factory.mktemp("map")
    res = run_sweep(fmu, parse_scenario(BASE), parse_grid(GRID), out, client, case_name="lumped", progress=False)
    return out, res


def _reference(fmu, tmp_path, rpm, wob_kn) -> dict:
    """The point run by run_cosim into MCAP, its metrics over the second half computed here."""
    sc = parse_scenario({**BASE, "rpm": {"initial": f"{rpm} rpm"}, "wob": {"initial": f"{wob_kn} kN"}})
    res = run_cosim(fmu, sc, tmp_path / f"ref-{rpm}-{wob_kn}.mcap", progress=False)
    assert not res.failed
    log = read_log(res.path)
    b, s, h = log.series["/bit"], log.series["/surface"], log.series["/hook"]
    w = b["sim_time"] >= sc.duration / 2 - 1e-12
    om = b["omega"][w]
    return {"ssi": (om.max() - om.min()) / (2 * om.mean()), "lateral_max": np.abs(b["lateral"][w]).max(),
            "contact_force_max": h["contact_force_max"][w].max(),
            "contact_force_p99": np.percentile(h["contact_force_max"][w], 99),
            "torque_mean": s["torque"][w].mean(), "torque_std": s["torque"][w].std()}


def test_local_cluster_map_equals_the_points_run_one_by_one_through_mcap(fmu, local_map, tmp_path):
    out, res = local_map
    ds = res.dataset
    assert ds["ssi"].dims == ("rpm", "wob") and ds["rpm"].attrs["units"] == "rpm" and ds["wob"].attrs["units"] == "N"
    np.testing.assert_allclose(ds["wob"].values, [30e3, 60e3])
    assert (ds["status"].values == DONE).all() and len(res.computed) == 4
    assert ds.attrs["fmu_token"] == hashlib.sha256(Path(fmu).read_bytes()).hexdigest()
    assert ds.attrs["scenario"] == "sweep-test" and ds.attrs["case"] == "lumped" and ds.attrs["package_version"]
    for i, rpm in enumerate((40, 70)):
        for j, wob in enumerate((30, 60)):
            ref = _reference(fmu, tmp_path, rpm, wob)
            for k, v in ref.items():  # same FMU, same inputs, deterministic: equal to round-off
                np.testing.assert_allclose(ds[k].values[i, j], v, rtol=1e-12, atol=1e-12, err_msg=k)
    assert np.isnan(ds["rop_mean"].values).all()  # bit law 0 gives no ROP
    reopened = xr.open_zarr(out / "sweep.zarr", consolidated=False)
    np.testing.assert_array_equal(reopened["ssi"].values, ds["ssi"].values)
    rows = (out / "sweep.csv").read_text().splitlines()
    assert len(rows) == 5 and rows[0].startswith("rpm,wob,")


def test_same_map_on_a_dask_scheduler_with_two_worker_processes(fmu, local_map, tmp_path):
    import distributed
    dask = Path(sys.executable).with_name("dask")
    sched_file = tmp_path / "scheduler.json"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(sched_file)], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        while not sched_file.is_file():  # wait for the scheduler to write its address
            assert procs[0].poll() is None, "dask scheduler exited"
            time.sleep(0.05)
        for _ in range(2):
            procs.append(subprocess.Popen([str(dask), "worker", "--scheduler-file", str(sched_file),
                                           "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"], env=env,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with distributed.Client(scheduler_file=str(sched_file)) as c:
            c.wait_for_workers(2)
            assert len(c.scheduler_info()["workers"]) == 2
            res = run_sweep(fmu, parse_scenario(BASE), parse_grid(GRID), tmp_path / "remote", c,
                            case_name="lumped", progress=False)
            # the workers unzipped the FMU into its hash-keyed folder
            token = res.dataset.attrs["fmu_token"]
            assert all(c.run(lambda t: (worker_fmu_path(t) / "modelDescription.xml").is_file(), token).values())
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs:
            p.wait()
    ref = local_map[1].dataset
    for k in ("ssi", "lateral_max", "contact_force_max", "torque_mean"):
        np.testing.assert_allclose(res.dataset[k].values, ref[k].values, rtol=1e-12, atol=1e-12)


def test_resume_after_an_interruption_computes_only_the_missing_points(fmu, client, local_map, tmp_path):
    sc, axes = parse_scenario(BASE), parse_grid(GRID)
    first = run_sweep(fmu, sc, axes, tmp_path, client, case_name="lumped", progress=False, stop=lambda n: n >= 2)
    assert first.interrupted and len(first.computed) == 2
    assert (first.dataset["status"].values == DONE).sum() == 2
    kept = first.dataset["ssi"].values.copy()
    second = run_sweep(fmu, sc, axes, tmp_path, client, case_name="lumped", progress=False)
    all_points = {(i, j) for i in range(2) for j in range(2)}
    assert set(second.computed) == all_points - set(first.computed) and second.stored == 2
    done = first.dataset["status"].values == DONE
    np.testing.assert_array_equal(second.dataset["ssi"].values[done], kept[done])  # not recomputed
    np.testing.assert_allclose(second.dataset["ssi"].values, local_map[1].dataset["ssi"].values, rtol=1e-12)
    third = run_sweep(fmu, sc, axes, tmp_path, client, case_name="lumped", progress=False)
    assert third.computed == () and third.stored == 4


def test_a_failing_point_is_stored_with_its_error_and_the_sweep_goes_on(fmu, client, tmp_path):
    # rtol = 2 is refused by the FMU at initialisation ("rtol: got 2; expected < 1")
    res = run_sweep(fmu, parse_scenario(BASE), parse_grid(["rpm=40,70", "rtol=1e-4,2"]), tmp_path, client,
                    progress=False)
    ds = res.dataset
    assert (ds["status"].values[:, 0] == DONE).all() and (ds["status"].values[:, 1] == FAILED).all()
    assert res.failed == 2 and len(res.computed) == 4
    assert all("rtol" in e for e in ds["error"].values[:, 1]) and all(e == "" for e in ds["error"].values[:, 0])
    assert np.isfinite(ds["ssi"].values[:, 0]).all() and np.isnan(ds["ssi"].values[:, 1]).all()
    again = run_sweep(fmu, parse_scenario(BASE), parse_grid(["rpm=40,70", "rtol=1e-4,2"]), tmp_path, client,
                      progress=False)
    assert again.computed == ()  # a failure is a stored result, not a missing point


def test_a_point_gives_identical_metrics_fresh_and_after_other_points_on_a_reused_worker(fmu, tmp_path):
    # one worker process: the point first (nothing run before it in that process), then other
    # points (one refused by the FMU) on the same worker and its kept FMU copy, then the point
    # again. Same FMU, same inputs, a new instance each time: bitwise equal unless state leaks
    # between points (the FMU library's globals, the kept files, the worker's caches)
    sc = parse_scenario(BASE)
    data = Path(fmu).read_bytes()
    token = hashlib.sha256(data).hexdigest()

    def point(rpm, wob, params=None):
        return (run_point, data, token, point_scenario(sc, {"rpm": rpm, "wob": wob}), params or {}, None, 1e-3)

    with dask_client(1) as c:
        fresh = c.submit(*point(55, 45e3), pure=False).result()
        for args in (point(40, 30e3), point(70, 60e3, {"rtol": 2.0}), point(70, 60e3)):
            c.submit(*args, pure=False).result()
        again = c.submit(*point(55, 45e3), pure=False).result()
    assert fresh["error"] == again["error"] == ""
    for k in (*METRICS, "t_end"):
        np.testing.assert_array_equal(again["values"][k], fresh["values"][k], err_msg=k)


def test_points_in_batches_give_the_results_of_single_points(fmu, client, local_map, tmp_path):
    sc = parse_scenario(BASE)
    res = run_sweep(fmu, sc, parse_grid(GRID), tmp_path / "b3", client, case_name="lumped", progress=False, batch=3)
    assert (res.dataset["status"].values == DONE).all()
    for k in (*METRICS, "t_end"):
        np.testing.assert_array_equal(res.dataset[k].values, local_map[1].dataset[k].values, err_msg=k)
    # a point the FMU refuses, in one task with good points: stored failed, the others done
    grid = parse_grid(["rpm=40,70", "rtol=1e-4,2"])
    one = run_sweep(fmu, sc, grid, tmp_path / "b4", client, progress=False, batch=4)
    assert (one.dataset["status"].values == [[DONE, FAILED], [DONE, FAILED]]).all() and one.failed == 2


def _ok(x):
    return {"values": {"v": float(x)}, "error": ""}


def _raises(x):
    raise RuntimeError(f"lost {x}")


def test_a_batch_whose_task_raised_is_split_and_only_its_bad_point_is_failed(client, tmp_path):
    # a task that raises (as KilledWorker after its retries does) takes no good point with it
    store = PointStore(tmp_path / "s.zarr", {"i": ([0, 1, 2], "1")}, {"v": ("1", "value", ())}, {}, {})
    tasks = {(0,): (_ok, 0), (1,): (_raises, 1), (2,): (_ok, 2)}
    computed, n_failed, interrupted = drive(client, store, tasks, retries=0, progress=False, batch=3)
    assert sorted(computed) == [(0,), (1,), (2,)] and n_failed == 1 and not interrupted
    ds = store.dataset()
    assert list(ds["status"].values) == [DONE, FAILED, DONE] and "lost 1" in str(ds["error"].values[1])
    np.testing.assert_array_equal(ds["v"].values[[0, 2]], [0.0, 2.0])


def test_a_folder_holding_another_sweep_is_refused(fmu, client, local_map):
    with pytest.raises(CaseError, match="--out"):
        run_sweep(fmu, parse_scenario(BASE), parse_grid(["rpm=40:70:3", "wob=30kN,60kN"]), local_map[0], client,
                  progress=False)


@pytest.mark.parametrize("grid, words", [
    ("rpm=40:200:0", "at least one value"),
    ("rpm=100:100:5", "empty range"),
    ("spin=1:2:2", "a key among"),
    ("wob=5m:10m:3", "another dimension"),
    ("rpm=40 rpm:2 kN:3", "another dimension"),
    ("rpm", "KEY=A:B:N"),
    ("bit_law=0:1:3", "whole numbers"),
])
def test_bad_grid_is_one_line_and_exit_2(grid, words, capsys, tmp_path):
    code = main(["sweep", "paper-3d", "--scenario", "bench-60s", "--grid", grid, "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and words in err and "--grid" in err
    assert not any(tmp_path.iterdir())  # nothing exported, nothing stored


def test_sweep_command_writes_store_csv_map_png_and_rrd(fmu, tmp_path, capsys):
    code = main(["sweep", "lumped", "--fmu", str(fmu), "--scenario", _scenario_file(tmp_path), "--grid", "rpm=40,70",
                 "--grid", "wob=30kN,60kN", "--out", str(tmp_path / "m"), "--workers", "1", "--no-campbell",
                 "--no-progress"])
    assert code == 0, capsys.readouterr().err
    for name in ("sweep.zarr", "sweep.csv", "stick_slip_map.png", "sweep.rrd"):
        assert (tmp_path / "m" / name).exists(), name
    assert (tmp_path / "m" / "stick_slip_map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "4 points computed now (0 failed)" in capsys.readouterr().out


def _scenario_file(tmp_path) -> str:
    p = tmp_path / "sweep-test.toml"
    p.write_text('name = "sweep-test"\nduration = "2 s"\nstep = "5 ms"\n')
    return str(p)
