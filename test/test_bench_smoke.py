"""The benchmark scripts run end to end on a few steps each, so they cannot rot. No timing is asserted."""
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_bench_smoke(tmp_path):
    out = tmp_path / "results.json"
    r = subprocess.run([sys.executable, os.path.join(ROOT, "bench", "run_all.py"), "--smoke", "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"bench smoke failed (rc {r.returncode}):\n{r.stdout[-4000:]}\n{r.stderr[-4000:]}"
    res = json.loads(out.read_text())
    assert res["_machine"]["smoke"] is True
    assert res["annr_step"]["samples"] == 50 and res["annr_step"]["median_us"] > 0
    assert res["lockstep_dds_15s"]["codes"] == {"sim": 0, "recorder": 0, "controller_arm1": 0, "controller_arm2": 0}
    assert res["lockstep_dds_15s"]["steps"] == 51                 # 0.2 s at 250 Hz, every state recorded
    assert res["recorder"]["drops"] == 0
    assert res["sweep_100"]["ok"] == 2
    for key in ("realtime_250hz_60s_fifo", "realtime_500hz_60s_fifo"):      # SCHED_FIFO refused = a warning, not a failure
        assert set(res[key]["codes"].values()) == {0} and res[key]["realtime_priority"] == 50
    for v in res["transport_floor"].values():                             # every floor run completed its steps
        assert v["completed"] == [100] and min(v["steps_per_s_all"]) > 0, v
    assert res["transport_floor"]["with_exchange_and_sink"]["messages_per_step"] == 6
    assert res["cpu_availability"]["one_busy_loop"]["workers"] == 1
    assert len(res["_table"]) == 15


def test_cpu_probe_counts_the_periods_a_stall_hits():
    sys.path.insert(0, os.path.join(ROOT, "bench"))
    import vcpu_probe
    # 1 s of 4 ms periods (250). A 1 ms gap is within the 2 ms slack; a 3 ms gap from 10.5 ms hits
    # periods 2 and 3; an 8.5 ms gap from 99 ms hits 24..26; the last one is clipped at the end of the run.
    gaps = [(0.050, 0.001), (0.0105, 0.003), (0.099, 0.0085), (0.999, 0.010)]
    assert vcpu_probe.windows_hit(gaps, 1.0, 4e-3, 2e-3) == (2 + 3 + 1) / 250
    assert vcpu_probe.windows_hit([], 1.0, 4e-3, 2e-3) == 0.0
