"""Sweeps on a real Dask cluster: a `dask scheduler` and two `dask worker` processes on localhost, as
separate OS processes, reached through `--scheduler tcp://127.0.0.1:<port>`; every process is stopped after."""
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

DASK = os.path.join(os.path.dirname(sys.executable), "dask")
METRIC_COLS = ("status", "b1x", "b1y", "b2x", "b2y", "rms_dx_mm", "rms_dy_mm", "rms_dR_mrad", "fint_mean_N",
               "rel_base_err_x_mm", "rel_base_err_y_mm", "common_mode_err_x_mm")


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def cluster():
    from distributed import Client
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    procs = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              **quiet)]
    procs += [subprocess.Popen([DASK, "worker", addr, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                                "--name", f"w{i}"], **quiet) for i in range(2)]
    try:
        deadline = time.monotonic() + 60
        while True:                                            # the scheduler takes a moment to listen
            try:
                with Client(addr, timeout="5s") as c:
                    c.wait_for_workers(2, timeout=60)
                break
            except (OSError, TimeoutError):
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        yield addr, procs[1:]
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait(timeout=30)
    assert all(p.poll() is not None for p in procs)


def _rows(rows):
    return [{k: r.get(k) for k in METRIC_COLS} for r in rows]


def test_a_sweep_on_a_dask_scheduler_equals_the_local_pool(cluster, tmp_path):
    from coop_batch.sweeps import sweep
    addr, _ = cluster
    args = (6, 0.03, "annr", "", "circle", 2.5, 2, 7)
    local, _, _ = sweep(*args, str(tmp_path / "local"), progress=False)
    remote, csv_path, md = sweep(*args, str(tmp_path / "dask"), progress=False, scheduler=addr)
    assert len(remote) == 6 and all(r["status"] == "ok" for r in remote)
    assert _rows(remote) == _rows(local)                       # bit-identical metrics, engine-independent
    assert os.path.exists(str(tmp_path / "dask.parquet")) and "on tcp://127.0.0.1" in open(md).read()


def test_a_worker_killed_mid_sweep_loses_no_run(cluster, tmp_path):
    from distributed import Client
    from coop_batch import sweeps
    from coop_batch.batch import Scenario
    addr, workers = cluster
    jobs = [(i, dict(Scenario(duration=4.0, believed_bases={1: (-0.4 + 0.002 * i, 0.0)}).__dict__)) for i in range(10)]
    out = {}
    t = threading.Thread(target=lambda: out.update(zip(("rows", "info"), sweeps.run_jobs(jobs, addr, progress=False))))
    with Client(addr, timeout="10s") as watch:
        w0 = next(a for a, w in watch.scheduler_info()["workers"].items() if w["name"] == "w0")
        t.start()
        deadline = time.monotonic() + 60
        while not watch.processing().get(w0) and time.monotonic() < deadline:   # w0 has a run in flight
            time.sleep(0.05)
        time.sleep(0.3)
        workers[0].send_signal(signal.SIGKILL)
    t.join(timeout=300)
    rows, info = out["rows"], out["info"]
    assert [r["run"] for r in rows] == list(range(10)) and all(r["status"] == "ok" for r in rows)
    assert info["retries"] >= 1                                # the killed worker's run, rescheduled and counted
    assert workers[0].wait(timeout=10) == -signal.SIGKILL
