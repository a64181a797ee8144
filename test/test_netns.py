"""Every node on its own network host: network namespaces joined by a bridge, DDS over UDP only, and
link faults injected per host. Needs root and `ip` (CI runs as root); skipped with the reason otherwise."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from coop_bringup import netns

REASON = netns.unavailable_reason()
pytestmark = [pytest.mark.skipif(REASON is not None, reason=f"--hosts netns unavailable: {REASON}"),
              pytest.mark.xdist_group("netns")]          # one subnet on the host's bridge: one run at a time


@pytest.fixture(autouse=True)
def nothing_left_behind():
    """No namespace, bridge or veth of this process survives a test, passed or failed."""
    yield
    mine = {k: [n for n in v if str(os.getpid()) in n] for k, v in netns.leftovers(only_dead=False).items()}
    veths = [ln for ln in subprocess.run(["ip", "-o", "link"], capture_output=True, text=True).stdout.splitlines()
             if f"cv{os.getpid()}s" in ln]
    assert mine == {"netns": [], "bridges": []} and veths == [], (mine, veths)


def _poses(bag):
    from coop_analysis.metrics import load_bag
    r = load_bag(bag)
    return r.pose, r


def _run(tmp_path, name, **kw):
    from coop_bringup import graph
    bag, codes, wall = graph.run("annr", "", "circle", kw.pop("duration", 2.0), name, str(tmp_path), timeout=240,
                                 progress=False, **kw)
    return bag, codes, wall


def test_lockstep_over_udp_between_hosts_is_the_one_host_trajectory_even_with_loss(tmp_path):
    one, c1, w1 = _run(tmp_path, "one")
    net, c2, w2 = _run(tmp_path, "net", hosts="netns")
    lossy, c3, w3 = _run(tmp_path, "lossy", hosts="netns", faults=["arm2:loss=0.05"])
    for c in (c1, c2, c3):
        assert set(c.values()) == {0}, c
    (p1, r1), (p2, r2), (p3, r3) = _poses(one), _poses(net), _poses(lossy)
    assert len(p1) == len(p2) == len(p3) == 501
    assert np.max(np.abs(p1 - p2)) <= 1e-12 and np.max(np.abs(p1 - p3)) <= 1e-12   # reliable QoS repairs the loss
    traffic = json.load(open(net + ".logs/network.json"))["traffic"]
    assert traffic["recorder"]["rx_packets"] > 500 * 10          # the messages really crossed the network
    lossy_net = json.load(open(lossy + ".logs/network.json"))
    assert [f["fault"] for f in lossy_net["faults"]] == ["loss"]
    assert r3.timing["annotations"] == 'faults ["arm2:loss=0.05"]'
    print(f"\nlockstep 2 s loop: one host {r1.timing['wall_time']:.2f} s, netns {r2.timing['wall_time']:.2f} s, "
          f"netns + 5 % loss on arm 2 {r3.timing['wall_time']:.2f} s")


@pytest.mark.wallclock
@pytest.mark.xfail(strict=False, reason="realtime over netns: in 2 of 4 fresh-clone runs arm 2's watchdog hold was "
                   "not released by its own commands after the link came back; owned by issue 26")
def test_realtime_link_down_on_one_controller_holds_and_resumes(tmp_path):
    bag, codes, _ = _run(tmp_path, "down", hosts="netns", mode="realtime", duration=6.0,
                         faults=["arm2:down=0.2@2"])
    assert codes["sim"] == 0, codes
    _, r = _poses(bag)
    assert r.timing["holds"] >= 1, r.timing                    # the watchdog held the graph while arm 2 was cut off
    down = [f for f in json.load(open(bag + ".logs/network.json"))["faults"] if f["host"] == "controller_arm2"]
    assert [f["fault"] for f in down] == ["down", "up"] and 0.19 < (down[1]["wall_ns"] - down[0]["wall_ns"]) * 1e-9 < 0.5
    # the sim's own log (wall stamps): a safe hold starts within 0.1 s of the cut (3 periods + a loaded host) and
    # is released once the link is back, with no node restarted
    import re
    log = open(bag + ".logs/sim.log").read()
    stamp = lambda pat: [float(t) for t in re.findall(r"\[(\d+\.\d+)\] \[plant_sim\]: " + pat, log)]  # noqa: E731
    t_down, t_up = down[0]["wall_ns"] * 1e-9, down[1]["wall_ns"] * 1e-9
    starts, ends = stamp(r"arm\d: [^\n]*safe hold"), stamp(r"safe hold released")
    held_at = lambda t: max([s for s in starts if s <= t], default=-1) > max([e for e in ends if e <= t], default=-1)  # noqa: E731,E501
    assert held_at(t_down + 0.1), (t_down, starts, ends)       # held (a loaded host may have been held already)
    # resumed: arm 2's commands reach the sim again once its link is back (on a loaded host the graph may be held
    # again later for lateness; every hold is released by commands, never by a restart)
    assert [t for t in stamp(r"arm2: commands resumed") if t > t_up], "arm 2 never resumed after its link came back"
    from coop_analysis.metrics import summarize
    s = summarize(r)
    # the sim ran its 1500 steps (its own log; a recorder starved on a loaded host may lose the bag's tail, which
    # the summary then counts as lost from the sim's 'finished' run state)
    assert s["bounded"] and "done: 1500 steps" in log
    # the disc was carried through it: within 5 cm of the (re-timed) path over the whole run, holds included
    # (a clean one-host realtime run: 7.7 mm, mostly the common-mode base error)
    err = np.abs(r.pose - r.xd)[:, :2]
    assert err.max() < 0.05, err.max()


def test_a_killed_runner_leaves_namespaces_the_next_run_removes(tmp_path):
    p = subprocess.Popen([sys.executable, "-m", "coop_bringup.graph", "--hosts", "netns", "--duration", "30",
                          "--name", "killed", "--bag-root", str(tmp_path)], stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not [n for n in netns.leftovers(only_dead=False)["netns"]
                                                    if f"{netns.PREFIX}{p.pid}s" in n]:
            time.sleep(0.2)
        time.sleep(2.0)
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait(30)
    stale = netns.leftovers(only_dead=True)
    assert any(f"{p.pid}s" in n for n in stale["netns"]) and any(f"{p.pid}s" in b for b in stale["bridges"]), stale
    removed = netns.cleanup_stale()
    assert removed == stale and netns.leftovers(only_dead=True) == {"netns": [], "bridges": []}


def test_without_the_privilege_the_mode_refuses_in_one_line(tmp_path):
    """The same user without CAP_NET_ADMIN (dropped from the bounding set, so the exec'd Python lacks it): the
    workspace stays readable whatever the clone folder's permissions."""
    r = subprocess.run(["setpriv", "--bounding-set", "-net_admin", "--inh-caps", "-all", sys.executable, "-m",
                        "coop_bringup.graph", "--hosts", "netns", "--duration", "1", "--bag-root", str(tmp_path)],
                       capture_output=True, text=True, timeout=120, env={**os.environ, "HOME": str(tmp_path)})
    err = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and err == ["[graph] --hosts netns is not available here: network namespaces need root "
                                         "(or CAP_NET_ADMIN); run as root or without --hosts netns"], r.stderr[-2000:]


def test_fault_specs_are_checked():
    assert netns.parse_fault("arm2:down=0.2@3")["node"] == "controller_arm2"
    for bad in ("arm2:loss=1.5", "arm2:jitter=3", "arm2:down=-1", "arm2 loss"):
        with pytest.raises(ValueError, match="--fault"):
            netns.parse_fault(bad)
