"""Run the graph as separate OS processes: sim, two controllers, recorder (the demo and reproduce path).

  python -m coop_analysis.graph --law annr --trajectory circle --name demo --figures

Each node's log goes to bags/<name>.logs/<node>.log. All processes are stopped by PID at the end,
also on Ctrl-C. With a real /opt/ros/jazzy the same executables are what `ros2 run` starts.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time


def executable(pkg: str, exe: str) -> list:
    from ament_index_python.packages import get_package_prefix
    return [os.path.join(get_package_prefix(pkg), "lib", pkg, exe)]


def config(pkg: str, name: str) -> str:
    from ament_index_python.packages import get_package_share_directory
    return os.path.join(get_package_share_directory(pkg), "config", name)


def _die_with_parent():
    """Child pre-exec (Linux): get SIGTERM if the runner itself is killed, so no node is orphaned."""
    try:
        import ctypes
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG = 1
    except OSError:
        pass


class Graph:
    """Start/stop a set of processes; every one is stopped by PID, whatever happens."""

    def __init__(self, log_dir: str):
        self.log_dir = log_dir
        os.makedirs(log_dir, exist_ok=True)
        self.procs = {}

    def start(self, name, argv, env=None):
        log = open(os.path.join(self.log_dir, f"{name}.log"), "w")
        p = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True,
                             preexec_fn=_die_with_parent)
        self.procs[name] = (p, log)
        return p

    def stop(self, name, sig=signal.SIGINT, timeout=10.0):
        p, log = self.procs[name]
        if p.poll() is None:
            p.send_signal(sig)
            try:
                p.wait(timeout)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        log.close()
        return p.returncode

    def stop_all(self):
        return {n: self.stop(n) for n in list(self.procs)}


def run(law="annr", variant="", trajectory="circle", duration=15.0, name="run", bag_root="bags", mode="lockstep",
        rate=250.0, record=True, timeout=None, progress=True, extra_ctrl_args=(), extra_sim_args=(), realtime_priority=0):
    """Returns (bag_dir or None, {node: exit code}, wall seconds)."""
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    bag_dir = os.path.abspath(os.path.join(bag_root, name))
    g = Graph(bag_dir + ".logs")
    extra = "1" if record else "0"
    rt = ("-p", f"realtime_priority:={int(realtime_priority)}") if realtime_priority else ()
    sim_cfg = config("coop_plant_sim", f"{trajectory}.yaml" if trajectory in ("circle", "straight") else "circle.yaml")
    t0 = time.monotonic()
    codes = {}
    try:
        if record:
            g.start("recorder", executable("coop_analysis", "recorder") + [
                "--ros-args", "-p", f"bag_root:={os.path.abspath(bag_root)}", "-p", f"run_name:={name}"], env)
        for arm in (1, 2):
            g.start(f"controller_arm{arm}", executable("coop_annr_controller", "controller") + [
                "--ros-args", "-r", f"__ns:=/arm{arm}", "--params-file", config("coop_annr_controller", f"arm{arm}.yaml"),
                "-p", f"law:={law}", *(["-p", f"variant:={variant}"] if variant else []), "-p", f"trajectory:={trajectory}",
                "-p", f"rate:={float(rate)}", "-p", f"mode:={mode}", "-p", f"extra_subscribers:={extra}", *rt, *extra_ctrl_args], env)
        sim = g.start("sim", executable("coop_plant_sim", "sim") + [
            "--ros-args", "--params-file", sim_cfg, "-p", f"duration:={float(duration)}", "-p", f"mode:={mode}",
            "-p", f"rate:={float(rate)}", "-p", f"extra_subscribers:={extra}", *rt, *extra_sim_args], env)
        deadline = None if timeout is None else t0 + timeout
        shown = 0
        sim_log = os.path.join(g.log_dir, "sim.log")
        while sim.poll() is None:
            if deadline and time.monotonic() > deadline:
                print(f"[graph] timeout after {timeout} s; stopping", file=sys.stderr)
                break
            dead = [n for n, (p, _) in g.procs.items() if n != "sim" and p.poll() is not None]
            if dead:
                print(f"[graph] {', '.join(dead)} exited early; see {g.log_dir}", file=sys.stderr)
                break
            if progress:
                lines = open(sim_log).read().splitlines()
                for line in lines[shown:]:
                    if "progress" in line or "done" in line or "ERROR" in line:
                        print("[sim]", line.split("]: ", 1)[-1], flush=True)
                shown = len(lines)
            time.sleep(0.2)
    finally:
        # publishers first, the recorder last: it must still be there to take the controllers' final messages
        for n in sorted(g.procs, key=lambda n: (n == "recorder", n != "sim")):
            codes[n] = g.stop(n)
    wall = time.monotonic() - t0
    return (bag_dir if record else None), codes, wall


def _interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv=None):
    # Ctrl-C and SIGTERM unwind through run()'s `finally`, which stops every node by PID (also when a
    # non-interactive shell started us with SIGINT ignored).
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--law", default="annr", choices=("annr", "pid", "erc"))
    ap.add_argument("--variant", default="")
    ap.add_argument("--trajectory", default="circle")
    ap.add_argument("--duration", type=float, default=15.0)
    ap.add_argument("--mode", default="lockstep", choices=("lockstep", "realtime"))
    ap.add_argument("--rate", type=float, default=250.0)
    ap.add_argument("--name", default=time.strftime("run_%Y%m%d_%H%M%S", time.gmtime()))
    ap.add_argument("--bag-root", default="bags")
    ap.add_argument("--figures", action="store_true", help="write the paper-style figures next to the bag")
    ap.add_argument("--timeout", type=float, default=600.0)
    ap.add_argument("--realtime-priority", type=int, default=0,
                    help="SCHED_FIFO priority (1-99) for the sim and controllers; needs CAP_SYS_NICE; 0 = off")
    a = ap.parse_args(argv)
    print(f"[graph] {a.law}{'/' + a.variant if a.variant else ''} on '{a.trajectory}', {a.duration} s, {a.mode} "
          f"@ {a.rate} Hz; 4 processes; logs in {os.path.join(a.bag_root, a.name)}.logs/")
    try:
        bag, codes, wall = run(a.law, a.variant, a.trajectory, a.duration, a.name, a.bag_root, a.mode, a.rate, True,
                               a.timeout, realtime_priority=a.realtime_priority)
    except KeyboardInterrupt:
        print(f"[graph] interrupted; all nodes stopped. Logs: {os.path.join(a.bag_root, a.name)}.logs/", file=sys.stderr)
        return 130
    print(f"[graph] finished in {wall:.1f} s wall; exit codes {codes}")
    if any(c not in (0, None) for c in codes.values()) or not os.path.exists(os.path.join(bag, "metadata.yaml")):
        print(f"[graph] something failed; read the logs in {bag}.logs/", file=sys.stderr)
        return 1
    from .cli import summary_text
    from .metrics import load_bag, summarize
    print(summary_text(a.name, summarize(load_bag(bag))))
    print(f"bag: {bag}")
    if a.figures:
        from .plots import all_figures
        for p in all_figures([load_bag(bag)], [a.name], bag + ".figures"):
            print(f"figure: {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
