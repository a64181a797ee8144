"""The benchmark scripts run end to end on a few steps each, so they cannot rot. No timing is asserted;
the host-stall tool is checked by what a process beside it sees."""
import json
import math
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_bench_smoke(tmp_path):
    out = tmp_path / "results.json"
    r = subprocess.run([sys.executable, os.path.join(ROOT, "bench", "run_all.py"), "--smoke", "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"bench smoke failed (rc {r.returncode}):\n{r.stdout[-4000:]}\n{r.stderr[-4000:]}"
    res = json.loads(out.read_text())
    assert res["_machine"]["smoke"] is True
    assert res["annr_step"]["samples"] == 50 and res["annr_step"]["median_us"] > 0
    assert res["auth_step"]["samples"] == 50 and res["auth_step"]["plain_median_us"] > 0
    lock = res["lockstep_dds_15s"]
    assert lock["codes"] == {"sim": 0, "recorder": 0, "controller_arm1": 0, "controller_arm2": 0, "progress": 0}, (
        lock.get("failed_logs"))
    assert lock["failed_logs"] == {}
    assert res["lockstep_dds_15s"]["steps"] == 51                 # 0.2 s at 250 Hz, every state recorded
    assert res["recorder"]["drops"] == 0
    assert res["sweep_100"]["ok"] == 2
    # SCHED_FIFO refused = a warning, not a failure
    assert set(res["realtime_250hz_60s"]["codes"].values()) == {0} and res["realtime_250hz_60s"]["realtime_priority"] == 0
    assert res["realtime_250hz_60s"]["pinned"] is (len(os.sched_getaffinity(0)) >= 2)     # the graph's default
    assert res["lockstep_dds_15s"]["pinned"] is False
    fifo = res["realtime_1khz_20s_fifo"]
    assert set(fifo["codes"].values()) == {0} and fifo["realtime_priority"] == 50
    # the stages that repeat a code path with other numbers are skipped in the smoke, and their rows say so
    skipped = {row["measure"].strip(): row["result"] for row in res["_table"] if row["result"].startswith("skipped")}
    assert set(skipped) == {"same, SingleThreadedExecutor", "realtime 500 Hz 60 s", "same, SCHED_FIFO 50",
                            "realtime 250 Hz tracking, 5 × 15 s"}, skipped
    assert res["realtime_tracking"] == {"skipped": "smoke"}
    assert "dx_mm" in res["lockstep_dds_15s"] and "holds" in res["realtime_250hz_60s"]   # (0.2 s: no window)
    assert res["realtime_250hz_60s_fifo"] == {"skipped": "smoke"}
    assert sorted(res["transport_floor"]) == ["all_14_topics_sink_and_work", "with_exchange_and_sink"]
    for v in res["transport_floor"].values():                             # every floor run completed its steps
        assert v["completed"] == [100] and min(v["steps_per_s_all"]) > 0, v
    assert res["transport_floor"]["with_exchange_and_sink"]["messages_per_step"] == 6
    assert res["cpu_availability"]["wakeups"] > 0
    # a 0.3 s SCHED_FIFO smoke on a loaded 2-core host can starve the (nice 5) recorder of every per-step message:
    # the bench then says so (bag_error) instead of crashing; otherwise the stall attribution is there
    if "bag_error" in fifo:
        assert "not a coop" in fifo["bag_error"], fifo["bag_error"]
    else:
        assert "missed_steps_with_a_stall_pct" in fifo["canary"], fifo["canary"]
    measures = [row["measure"].strip() for row in res["_table"]]
    assert measures[:5] == ["ANNR control step (core)", "plant step (4 ms)", "same, MuJoCo engine",
                            "batch 15 s scenario", "lockstep DDS 15 s, 4 procs (events)"]
    mj = res["plant_step_mujoco"]
    assert mj["engine"] == "mujoco" and mj["samples"] == 20 and mj["median_us"] > 0, mj
    for stage in ("realtime 250 Hz 60 s", "realtime 500 Hz 60 s", "realtime 1 kHz 20 s, SCHED_FIFO 50", "recorder",
                  "100-run sweep, 2 cores", "CPU availability (host stalls)"):
        assert stage in measures, (stage, measures)           # every stage reports a row
    for row in res["_table"]:
        assert row["result"] and row["target"], row
        skipped = row["result"].startswith("skipped")
        assert (row["met"] is None) == (row["target"].startswith("(") or skipped), row   # a comparison: no verdict
    full = res["transport_floor"]["all_14_topics_sink_and_work"]
    assert full["hub_us"] == res["plant_step"]["median_us"] and full["messages_per_step"] == 14


def test_canary_coincidence_counts_windows_that_overlap_a_stall():
    sys.path.insert(0, os.path.join(ROOT, "bench"))
    import canary
    ms = 1_000_000
    # stalls as (wake-up ns, lateness s): [8, 10] ms (2 ms) and [50, 50.5] ms (0.5 ms: below the 1 ms cut)
    stalls = [(10 * ms, 2e-3), (int(50.5 * ms), 0.5e-3)]
    windows = [(0, 4 * ms), (4 * ms, 8 * ms), (9 * ms, 12 * ms), (48 * ms, 52 * ms)]
    assert canary.coincidence(stalls, windows) == 2 / 4          # the touching one at 8 ms and the one inside
    assert canary.coincidence(stalls, windows, min_late_s=0.1e-3) == 3 / 4
    assert canary.coincidence([], windows) == 0.0 and canary.coincidence(stalls, []) == 0.0


def test_n_arms_bench_smoke(tmp_path):
    out = tmp_path / "n_arms.json"
    r = subprocess.run([sys.executable, os.path.join(ROOT, "bench", "n_arms.py"), "--smoke", "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"n-arm bench smoke failed (rc {r.returncode}):\n{r.stdout[-4000:]}\n{r.stderr[-4000:]}"
    res = json.loads(out.read_text())
    assert [(c["arms"], c["topology"]) for c in res["cases"]] == [(2, "complete"), (4, "ring")]   # (the smoke subset)
    for c in res["cases"]:
        assert set(c["codes"].values()) == {0} and len(c["codes"]) == c["arms"] + 3 and c["lost"] == 0, c
    # every arm adds its 5 per-step topics (joint_states, grasp_wrench, command, estimate, status) to the sim's 4;
    # each carries every step (a state the sim re-sent to a slow starter is counted apart)
    assert [c["per_step_topics"] for c in res["cases"]] == [5 * c["arms"] + 4 for c in res["cases"]], res["cases"]
    assert all(c["unrecorded"] == {"skipped": "smoke", "steps_per_s": None} for c in res["cases"])


def test_a_stage_over_its_wall_clock_limit_is_reported_failed_and_the_bench_goes_on():
    sys.path.insert(0, os.path.join(ROOT, "bench"))
    import run_all
    R = {}
    run_all.stage(R, "stuck", 0.3, time.sleep, 60)               # a stage that would hang
    assert R["stuck"] == {"failed": "over its wall-clock limit of 0.3 s"}
    run_all.stage(R, "broken", 5, lambda: {}["x"])
    assert R["broken"] == {"failed": "KeyError: 'x'"}
    run_all.stage(R, "fine", 5, lambda: {"x": 1})                  # the next stage runs as usual
    assert R["fine"] == {"x": 1}
    assert run_all.row(R, ["fine", "stuck"], "m", "t", lambda: ("r", True)) == (
        "m", "stage failed: stuck: over its wall-clock limit of 0.3 s", "t", False)
    assert run_all.row(R, ["fine"], "m", "t", lambda: (f"{R['fine']['y']}", True)) == (
        "m", "no result (KeyError: 'y')", "t", False)
    assert run_all._rt_row("rt", R["stuck"], 99.0) == (
        "rt", "stage failed: over its wall-clock limit of 0.3 s", "≥ 99.0 %", False)
    # misses no host stall explains, as a share of all steps: 10 missed of 1000, 40 % of them during a stall
    assert run_all._unexplained_pct({"steps_missed_union": 10, "sim_steps": 1000,
                                     "canary": {"missed_steps_with_a_stall_pct": 40.0}}) == 0.6


def test_the_tracking_row_takes_the_worst_realtime_run_against_lockstep():
    sys.path.insert(0, os.path.join(ROOT, "bench"))
    import run_all
    runs = {"runs": [{"dx_mm": 0.036, "holds": 0}, {"dx_mm": 0.05, "holds": 2}]}
    text, met = run_all._tracking_row({"dx_mm": 0.03}, runs)
    assert text == "ΔX 0.036-0.050 mm in 2 runs (2 holds), lockstep 0.030 mm: worst 1.67×" and met
    assert run_all._tracking_row({"dx_mm": 0.02}, runs)[1] is False                  # 2.5×


def test_the_host_slowdown_is_each_stage_against_the_quickest_moment_of_the_same_run(tmp_path):
    """The canary's reference work per stage, the repeated stage's runs included; a stage without a canary has
    no slowdown."""
    sys.path.insert(0, os.path.join(ROOT, "bench"))
    import canary
    import run_all
    R = {"cpu_availability": {"work_us_median": 90.0}, "realtime_250hz_60s": {"canary": {"work_us_median": 120.0}},
         "realtime_tracking": {"runs": [{"canary": {"work_us_median": 80.0}}, {"canary": {"work_us_median": 200.0}}]},
         "plant_step": {"median_us": 10.0}, "lockstep_dds_15s": {"canary": None}}
    ref = run_all.quickest_work_us(R)
    assert ref == 80.0
    assert canary.slowdown(R["realtime_250hz_60s"]["canary"], ref) == 1.5
    assert math.isnan(canary.slowdown({}, ref)) and math.isnan(run_all.quickest_work_us({"x": {}}))
    out = os.path.join(str(tmp_path), "canary.json")           # its own process: it puts itself at SCHED_FIFO 99
    subprocess.run([sys.executable, canary.__file__, "--seconds", "0.35", "--out", out], check=True, timeout=60)
    raw = json.load(open(out))
    assert len(raw["work"]) == raw["wakeups"] // canary.WORK_EVERY and all(w > 0 for w in raw["work"])
    res = canary.summarize({"fifo": True, "seconds": 1.0, "wakeups": 300, "stalls": [], "work": [3e-4, 1e-4, 2e-4]})
    assert (res["work_us_median"], res["work_us_p90"]) == (200.0, 200.0)


def test_the_graph_cpu_is_the_descendants_cpu_over_the_loop_only():
    """CpuSampler's rate is the CPU used between the two samples inside the window; a child's CPU counts, an
    excluded one's (the canary) does not."""
    sys.path.insert(0, os.path.join(ROOT, "bench"))
    import run_all
    s = run_all.CpuSampler.__new__(run_all.CpuSampler)
    s.samples = [(0, 0.0), (1_000_000_000, 0.5), (2_000_000_000, 1.5), (3_000_000_000, 1.6)]
    assert s.rate(500_000_000, 2_500_000_000) == 1.0 and math.isnan(s.rate(0, 900_000_000))
    busy = ("import sys, time\nwhile time.process_time() < 0.2: pass\nprint('ready', flush=True)\ntime.sleep(60)")
    child = subprocess.Popen([sys.executable, "-c", busy], stdout=subprocess.PIPE)
    try:
        assert child.stdout.readline() == b"ready\n"
        with_child = run_all._descendants_cpu_s(os.getpid(), ())
        without = run_all._descendants_cpu_s(os.getpid(), (child.pid,))
        assert with_child - without >= 0.19            # its 0.2 s, to the clock tick
    finally:
        child.kill()
        child.wait()


PROBE = """
import os, sys, time
os.sched_setaffinity(0, {int(sys.argv[1])})
gaps, last = 0, time.perf_counter()
end = last + float(sys.argv[2])
while last < end:
    now = time.perf_counter()
    gaps += now - last >= 0.015
    last = now
print(gaps)
"""


def test_host_stalls_takes_each_cpu_away_for_its_bursts_and_refuses_bad_input():
    """20 ms bursts 20 ms apart for 1.5 s: a normal process on that CPU sees up to 25 gaps of 15+ ms a second (20
    here), where the host alone makes few (4 beside a normal busy loop on the same CPU). Without the privilege: one
    line, exit 2."""
    tool = [sys.executable, os.path.join(ROOT, "bench", "host_stalls.py")]
    bad = subprocess.run(tool + ["--seconds", "0"], capture_output=True, text=True, timeout=30)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "--seconds must be > 0" in bad.stderr
    cpu = min(os.sched_getaffinity(0))
    stalls = subprocess.Popen(tool + ["--seconds", "1.5", "--busy-ms", "20", "20", "--gap-ms", "20", "20"],
                              stderr=subprocess.PIPE, text=True)
    try:
        probe = subprocess.run([sys.executable, "-c", PROBE, str(cpu), "1.0"], capture_output=True, text=True,
                               timeout=60)
    finally:
        _, err = stalls.communicate(timeout=60)
    if os.geteuid() != 0:
        assert stalls.returncode == 2 and err.strip() == "host_stalls: SCHED_FIFO needs root or CAP_SYS_NICE"
        return
    assert stalls.returncode == 0, err
    print("gaps of 15+ ms:", probe.stdout.strip())
    assert int(probe.stdout) >= 10, probe.stdout             # 1 s of probe inside the 1.5 s of bursts
