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
    assert len(res["_table"]) == 11
