"""Run the graph as separate OS processes: sim, N controllers, recorder (the demo and reproduce path).

  python -m coop_bringup.graph --law annr --trajectory circle --name demo --figures

Each node's log goes to bags/<name>.logs/<node>.log, each controller's checkpoint (its adapted state, for a
restart in the same run) to bags/<name>.logs/arm<i>.checkpoint.npz. The run's progress comes as data from
/sim/progress (`coop_bringup progress`, on the sim's host, into progress.log). All processes are stopped by PID at
the end, also on Ctrl-C. With a real /opt/ros/jazzy the same executables are what `ros2 run` starts.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field

from coop_annr_controller import trajectory as tr
from coop_common import auth, contract as C, defaults as D, exitguard, rosargs, rtsched, telemetry
from coop_common.ddsthreads import local_discovery_range
from coop_common.spec import ParameterError, check_all

from . import netns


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


NODE_STOP_WAIT = exitguard.stop_bound(C.RECORDER_DRAIN_S) + 1.0    # s, then SIGKILL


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

    def stop(self, names, sig=signal.SIGINT, timeout=None) -> dict:
        """Signal every one of `names` at once, then wait for each (killed after `timeout`); {name: exit code}.
        By default a node gets as long as its own exit guards take (`exitguard.stop_bound`), so a hung node ends
        with its own code and writes where it hung."""
        timeout = NODE_STOP_WAIT if timeout is None else timeout
        for name in names:
            p, _ = self.procs[name]
            if p.poll() is None:
                p.send_signal(sig)
        deadline = time.monotonic() + timeout
        codes = {}
        for name in names:
            p, log = self.procs[name]
            try:
                p.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
            log.close()
            codes[name] = p.returncode
        return codes


class GraphConfigError(ValueError):
    """Settings that must agree across nodes do not (refused before any node starts)."""


@contextlib.contextmanager
def _refused_as_config(kinds=ParameterError):
    """A node-level check's refusal (`kinds`) raised as a GraphConfigError with the same one line."""
    try:
        yield
    except kinds as exc:
        raise GraphConfigError(str(exc)) from None


RCL_ONLY_BOOLS = ("y", "n")               # rcl's parameter parser reads these as booleans; PyYAML does not


def _yaml_value(v) -> str:
    """A parameter value as one `-p name:=value` token (YAML; no shell quoting involved)."""
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_yaml_value(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):                 # quoted when YAML would read it as another type ("on", "1e3", "null")
        import yaml
        plain = v and isinstance(yaml.safe_load(v), str) and ":" not in v and v.lower() not in RCL_ONLY_BOOLS
        return v if plain else "'" + v.replace("'", "''") + "'"
    return str(v)


@dataclass
class NodeArgs:
    """What graph gives one node: its params files, then its parameter values, then the caller's own `--ros-args`
    arguments, later ones winning as rcl applies them. `values()` is what the node will read, for the checks
    across nodes; `argv()` is its command line, built from the same fields."""
    pkg: str
    exe: str
    node: str                                      # the node's name (for node-targeted `-p node:name:=value`)
    namespace: str = ""
    files: list = field(default_factory=list)
    params: dict = field(default_factory=dict)
    extra: list = field(default_factory=list)

    def values(self) -> dict:
        out = {}
        for path in self.files:
            out.update(rosargs.params_file_values(path))
        out.update(self.params)
        out.update(rosargs.command_line_values(["--ros-args", *self.extra], self.node))
        return out

    def argv(self) -> list:
        ns = ["-r", f"__ns:={self.namespace}"] if self.namespace else []
        files = [a for path in self.files for a in ("--params-file", path)]
        values = [a for k, v in self.params.items() for a in ("-p", f"{k}:={_yaml_value(v)}")]
        return executable(self.pkg, self.exe) + ["--ros-args", *ns, *files, *values, *self.extra]


def check_consistency(sim: dict, controllers: dict) -> None:
    """Refuse a graph whose nodes disagree on the rate or the trajectory, or whose sim does not start the disc
    where the trajectory starts (`controllers`: {name: params}). Raises GraphConfigError naming both sides."""
    rate = float(sim.get("rate", D.RATE_HZ))
    trajs = {}
    for name, p in controllers.items():
        r = float(p.get("rate", D.RATE_HZ))
        if r != rate:
            raise GraphConfigError(f"rate: the sim runs at {rate} Hz but {name} at {r} Hz; give every node the same rate")
        trajs[name] = tr.from_params({k: v for k, v in p.items() if k.startswith("trajectory.")})
    first = next(iter(trajs), None)
    for name, t in trajs.items():
        if t != trajs[first]:
            raise GraphConfigError(f"trajectory: {first} follows {trajs[first]} but {name} follows {t}")
    if first is not None:
        off = tr.start_mismatch(trajs[first], sim.get("initial_pose", D.INITIAL_POSE))
        if off:
            raise GraphConfigError(f"initial_pose: {off}; derive it from the trajectory")


def _layout(arms, topology, trajectory, duration):
    """The communication graph ({arm: neighbours}) of N arms, after checking that the layout can follow the whole
    trajectory (plant.check_layout): a bad one is refused here, before any process starts."""
    from coop_batch.batch import Scenario, layout_poses
    from coop_common import topology as T
    from coop_plant_sim.params import PlantParams
    from coop_plant_sim.plant import check_layout
    with _refused_as_config():
        check_layout(PlantParams.for_arms(int(arms)), layout_poses(Scenario(trajectory=trajectory,
                                                                            duration=duration if duration > 0 else 15)))
        return T.neighbours(int(arms), topology)


def _calibration_params(law, on, sensor_args):
    """The controllers' object_sensor / sensor.* parameters, matched to the tracker's rate and latency (D8)."""
    if not on or law != "annr":
        return {}
    from coop_batch.batch import sensor_calibration
    given = rosargs.command_line_values(["--ros-args", *sensor_args], "object_tracker")
    cal = sensor_calibration({k: float(given[k]) for k in ("rate", "latency") if k in given})
    return {"object_sensor": True, "sensor.rate": float(cal["rate"]), "sensor.apply_delay": cal["apply_delay"]}


def cpu_plan(mode: str, pin, controllers, cpus) -> dict:
    """{node: [cpu]} for the graph's nodes (rtsched.graph_cpus), or {} when nothing is pinned. `pin` None: pinned in
    realtime, where on a noisy 2-core host it cut the safe holds from 73 to 7 in 11 pairs of 15 s runs, and not in
    lockstep, which waits for every answer anyway (docs/architecture.md, "Pinning")."""
    if not (mode == "realtime" if pin is None else pin):
        return {}
    return rtsched.graph_cpus(controllers, cpus)


def _check_batch(mode, batch):
    """The telemetry batch the sim and the controllers are given, checked by its spec and against the sim's flow
    window in lockstep (GraphConfigError), before any process starts."""
    from coop_common.flow import FLOW_WINDOW
    with _refused_as_config():
        check_all([telemetry.TELEMETRY_BATCH], {"telemetry_batch": batch})
    if why := telemetry.batch_problem(mode, FLOW_WINDOW, batch):
        raise GraphConfigError(why)


def check_arguments(law, variant, duration, rate, realtime_priority, name, bag_root):
    """Every node-level argument checked by the nodes' own specs before any process starts (GraphConfigError)."""
    from coop_annr_controller.factory import check_variant
    from coop_plant_sim.sim_node import NODE_SPECS
    from coop_recorder.bagio import check_bag_name, check_bag_root
    specs = [s for s in NODE_SPECS if s.name in ("rate", "duration", "realtime_priority")]
    with _refused_as_config(ValueError):       # the bag checks raise ValueError
        check_all(specs, {"rate": rate, "duration": duration, "realtime_priority": realtime_priority})
        check_variant(law, variant)
        check_bag_name(name)
        check_bag_root(bag_root)
    if duration <= 0:
        raise GraphConfigError(f"--duration {duration}: a graph run needs a duration > 0 s (the sim's 0 = forever)")


def run(law="annr", variant="", trajectory="circle", duration=15.0, name="run", bag_root="bags", mode="lockstep",
        rate=250.0, record=True, timeout=None, progress=True, extra_ctrl_args=(), extra_sim_args=(), realtime_priority=0,
        arms=2, topology="complete", hosts=None, faults=(), object_sensor=False, sensor_args=(), calibrate=True,
        live=None, authenticate=True, pin=None, interface="coop", telemetry_batch=None, engine="builtin"):
    """Returns (bag_dir or None, {node: exit code}, wall seconds); `codes["graph"]` says why, when the run was cut
    short (a timeout, a node that exited early). `trajectory`: a name or a dict
    (coop_annr_controller.trajectory.make); the sim's initial pose is derived from it. `hosts="netns"`: every node
    on its own network host (coop_bringup.netns), DDS over UDP only; `faults`: netns.parse_fault strings.
    `object_sensor`: start the object tracker (`sensor_args`: its -p name:=value pairs); ANNR controllers then
    calibrate their absolute base from it (docs/control.md D8) unless `calibrate` is False. `live`: a port: start
    the viewer (coop_viewer viewer), which serves the run to the Foxglove app on ws://127.0.0.1:<port>.
    `authenticate`: a new run key (coop_common.auth) in the logs folder, given to the sim and every controller.
    `pin`: the sim alone on one CPU, the controllers on the others (rtsched.graph_cpus, each node's `cpu_affinity`);
    None = pinned in realtime (docs/architecture.md, "Pinning"), not in lockstep.
    `interface`: the sim's and the controllers' command interface (coop | ros2_control; the latter realtime only,
    and without a run key: its commands carry no MAC). `telemetry_batch`: steps per telemetry batch of the sim and
    every controller (coop_common.telemetry); None = its default for the mode and rate. `engine`: the sim's plant
    engine (coop_plant_sim.engines: builtin | mujoco)."""
    check_arguments(law, variant, duration, rate, realtime_priority, name, bag_root)
    if interface not in C.INTERFACES:
        raise GraphConfigError(f"--interface: one of {list(C.INTERFACES)}, got '{interface}'")
    from coop_plant_sim.engines import ENGINES
    if engine not in ENGINES:
        raise GraphConfigError(f"--engine: one of {list(ENGINES)}, got '{engine}'")
    if interface == "ros2_control" and mode != "realtime":
        raise GraphConfigError("--interface ros2_control runs on the joint states as they arrive: add --mode realtime")
    authenticate = authenticate and interface == "coop"
    from . import progress as watch                   # rclpy: only once a run really starts
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", local_discovery_range(env))     # this host only
    faults = [netns.parse_fault(f) if isinstance(f, str) else f for f in faults]
    if hosts not in (None, "netns"):
        raise GraphConfigError(f"--hosts: only 'netns' is known, got '{hosts}'")
    if faults and hosts is None:
        raise GraphConfigError("--fault needs --hosts netns (faults are injected on a node's own network host)")
    if live is not None and hosts:
        raise GraphConfigError("--live serves on this host's localhost: not with --hosts netns")
    if hosts and (why := netns.unavailable_reason()):
        raise netns.Unavailable(why)                  # before anything else: one clear line
    if hosts:                                         # UDPv4 alone; 10 ms heartbeats (fastdds_network.xml)
        env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET",
                   FASTRTPS_DEFAULT_PROFILES_FILE=config("coop_common", "fastdds_network.xml"))
        env.pop("FASTDDS_DEFAULT_PROFILES_FILE", None)
    bag_dir = os.path.abspath(os.path.join(bag_root, name))
    for taken in (bag_dir, bag_dir + ".logs"):          # never overwrite an earlier run's bag or logs
        if os.path.exists(taken):
            raise GraphConfigError(f"run name '{name}' is taken: {taken} exists; choose another --name")
    extra = 1 if record else 0
    rt = {"realtime_priority": int(realtime_priority)} if realtime_priority else {}     # and the telemetry batch
    rt["telemetry_batch"] = telemetry.default_batch(mode, rate) if telemetry_batch is None else int(telemetry_batch)
    _check_batch(mode, rt["telemetry_batch"])
    pose0 = [float(v) for v in tr.make(trajectory)(0.0)[0]]
    sim_cfg = config("coop_plant_sim", "straight.yaml" if trajectory == "straight" else "circle.yaml")
    nbrs = _layout(arms, topology, trajectory, duration)
    ctrls = {f"controller_arm{arm}": NodeArgs(
        "coop_annr_controller", "controller", "controller", namespace=f"/arm{arm}",
        files=[config("coop_annr_controller", f"arm{arm}.yaml")] if arm in D.ARMS else [],
        params={"arm": arm, "n_arms": arms, "peers": list(nbrs[arm]), "law": law,
                **({"variant": variant} if variant else {}), **tr.to_params(trajectory),
                "rate": float(rate), "mode": mode, "extra_subscribers": extra, "interface": interface, **rt,
                "checkpoint_file": os.path.join(bag_dir + ".logs", f"arm{arm}.checkpoint.npz"),
                "exit_with_sim": False,                     # this runner stops every node itself, the recorder last
                **_calibration_params(law, object_sensor and calibrate, sensor_args)},
        extra=list(extra_ctrl_args))
        for arm in nbrs}
    sim_node = NodeArgs("coop_plant_sim", "sim", "plant_sim", files=[sim_cfg],
                        params={"n_arms": arms, "duration": float(duration), "mode": mode, "rate": float(rate),
                                "initial_pose": pose0, "extra_subscribers": extra, "interface": interface,
                                "engine": engine, **rt},
                        extra=list(extra_sim_args))
    cpus = cpu_plan(mode, pin, list(ctrls), os.sched_getaffinity(0))
    for n, node in (("sim", sim_node), *ctrls.items()):
        if n in cpus:
            node.params["cpu_affinity"] = cpus[n]
    check_consistency(sim_node.values(), {n: c.values() for n, c in ctrls.items()})
    sim_argv = sim_node.argv()
    ctrl_argv = {n: c.argv() for n, c in ctrls.items()}
    names = (["recorder"] if record else []) + (["viewer"] if live is not None else []) + list(ctrl_argv) + (
        ["tracker"] if object_sensor else []) + ["sim"]
    bad = sorted({f["node"] for f in faults} - set(names))
    if bad:
        raise GraphConfigError(f"--fault on {bad}: no such node (nodes: {names})")
    net = netns.Hosts(names) if hosts else None      # raises netns.Unavailable with the reason
    pre = (lambda n: net.prefix(n)) if net else (lambda n: [])   # noqa: E731
    g = Graph(bag_dir + ".logs")
    key = ("-p", f"auth_key_file:={auth.create_key(os.path.join(g.log_dir, 'run.key'))}") if authenticate else ()
    # lockstep: every node on the sim's clock (/clock), so the bag's log time is the run's time (a 15 s run is a
    # 15 s bag) and each node's log stamps agree; realtime keeps wall time, as rosbag2 does
    clock = ["-p", "use_sim_time:=true"] if mode == "lockstep" else []
    sim_argv += [*key, *clock]
    ctrl_argv = {n: argv + [*key, *clock] for n, argv in ctrl_argv.items()}
    supervised = False
    if realtime_priority:          # above the nodes: its timeout and its stops run whatever they do
        why = rtsched.supervise(min(99, int(realtime_priority) + 10))
        supervised = why is None
        if why:
            print(f"[graph] cannot supervise at a real-time priority ({why}); the nodes' own guard still holds",
                  file=sys.stderr)
    t0 = time.monotonic()
    codes = {}
    pending = sorted(faults, key=lambda f: f["at"])
    try:
        if net:
            net.__enter__()
            for f in [f for f in pending if f["at"] <= 0 and f["kind"] != "down"]:
                _inject(net, f)
            pending = [f for f in pending if not (f["at"] <= 0 and f["kind"] != "down")]
        if record:
            note = json.dumps([f"{f['host']}:{f['kind']}={f['value']}" + (f"@{f['at']:g}" if f["at"] else "")
                               for f in faults]) if faults else ""
            g.start("recorder", pre("recorder") + executable("coop_recorder", "recorder") + [
                "--ros-args", "-p", f"bag_root:={os.path.abspath(bag_root)}", "-p", f"run_name:={_yaml_value(name)}",
                "-p", "exit_with_sim:=false", *(["-p", f"annotations:=faults {note}"] if note else []), *clock,
                "-p", f"realtime_priority:={rtsched.recorder_priority(realtime_priority)}"], env)
        if live is not None:                              # the live view: best effort, never slows the run
            g.start("viewer", executable("coop_viewer", "viewer") + ["--ros-args", "-p", f"port:={int(live)}", *clock],
                    env)
        for n, argv in ctrl_argv.items():
            g.start(n, pre(n) + argv, env)
        if object_sensor:                                 # the object tracker: on the sim's rate
            g.start("tracker", pre("tracker") + executable("coop_plant_sim", "tracker") + [
                "--ros-args", "-p", f"control_rate:={float(rate)}", "-p", "exit_with_sim:=false", *sensor_args, *clock],
                env)
        # the run's progress as data (/sim/progress), read on the sim's own network host
        g.start("progress", pre("sim") + executable("coop_bringup", "progress"), env)
        sim = g.start("sim", pre("sim") + sim_argv, env)
        deadline = None if timeout is None else t0 + timeout
        shown = 0
        sim_log = os.path.join(g.log_dir, "sim.log")
        while sim.poll() is None:
            if deadline and time.monotonic() > deadline:
                print(f"[graph] timeout after {timeout} s; stopping", file=sys.stderr)
                codes["graph"] = f"timeout after {timeout} s"
                break
            dead = [n for n, (p, _) in g.procs.items() if n != "sim" and p.poll() is not None]
            if dead:
                print(f"[graph] {', '.join(dead)} exited early; see {g.log_dir}", file=sys.stderr)
                codes["graph"] = f"{', '.join(dead)} exited early"
                break
            lines = open(sim_log).read().splitlines()
            for line in lines[shown:]:
                if progress and ("progress" in line or "done" in line or "ERROR" in line):
                    print("[sim]", line.split("]: ", 1)[-1], flush=True)
            shown = len(lines)
            now = watch.latest(os.path.join(g.log_dir, "progress.log"))
            while pending and now and now["t"] >= pending[0]["at"]:    # a fault at T: once the sim reports t >= T
                _inject(net, pending.pop(0))
            time.sleep(0.05)
    finally:
        # publishers first, the recorder last: it must still be there to take the controllers' final messages
        # (the sim, then every other node and the progress reader together, then the recorder)
        for group in (["sim"], [n for n in g.procs if n not in ("sim", "recorder")], ["recorder"]):
            codes.update(g.stop([n for n in group if n in g.procs]))
        if net:
            json.dump({"faults": net.faults, "traffic": net.traffic() if net.up else {}, "hosts": net.addr},
                      open(os.path.join(g.log_dir, "network.json"), "w"), indent=1)    # (bags/<name>.logs/)
            net.down()
        if supervised:
            rtsched.unsupervise()
    wall = time.monotonic() - t0
    return (bag_dir if record else None), codes, wall


def _inject(net, f):
    {"loss": net.loss, "rate": net.rate, "down": net.link_down}[f["kind"]](f["node"], f["value"])
    print(f"[graph] fault: {f['host']} {f['kind']} {f['value']}" + (f" at t >= {f['at']:g} s" if f["at"] else ""),
          file=sys.stderr, flush=True)


def _interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv=None):
    # Ctrl-C and SIGTERM unwind through run()'s `finally`, which stops every node by PID (also when a
    # non-interactive shell started us with SIGINT ignored).
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    from coop_plant_sim.engines import ENGINES
    ap = argparse.ArgumentParser(prog="python -m coop_bringup.graph", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--law", default="annr", choices=("annr", "pid", "erc"))
    ap.add_argument("--variant", default="")
    ap.add_argument("--trajectory", default="circle",
                    help="circle | straight | hold, or a JSON object such as '{\"type\": \"sinusoid\", \"offset\": "
                         "[0, 0.7, 0], \"amplitude\": [0.1, 0, 0], \"frequency\": [1, 0, 0]}'")
    ap.add_argument("--duration", type=float, default=15.0)
    ap.add_argument("--arms", type=int, default=2, help="N arms, 2..6 (layouts: coop_common.defaults)")
    ap.add_argument("--topology", default="complete",
                    help="communication graph: complete | ring | line | an edge list such as '1-2,2-3,3-1'")
    ap.add_argument("--hosts", default=None, choices=("netns",),
                    help="netns: every node on its own network host (a network namespace), DDS over UDP; needs root")
    ap.add_argument("--fault", action="append", default=[],
                    help="with --hosts netns: HOST:loss=P, HOST:down=SECONDS[@T] (once the sim reports t >= T s) or "
                         "HOST:rate=RATE (tc tbf, e.g. 1mbit); HOST is sim, recorder or arm<i>; repeatable")
    ap.add_argument("--object-sensor", action="store_true",
                    help="start the object tracker (coop_plant_sim tracker: /object/pose_measured, 50 Hz, 20 ms); ANNR "
                         "controllers calibrate their absolute base from it (docs/control.md D8)")
    ap.add_argument("--no-calibration", action="store_true",
                    help="with --object-sensor: record the measurements only, the controllers do not use them")
    ap.add_argument("--live", type=int, nargs="?", const=8765, default=None, metavar="PORT",
                    help="serve the run to the Foxglove app (ws://localhost:PORT, default 8765; coop_viewer viewer); "
                         "with --mode realtime to watch it at its own speed")
    ap.add_argument("--mode", default="lockstep", choices=("lockstep", "realtime"))
    ap.add_argument("--rate", type=float, default=250.0)
    ap.add_argument("--name", default=time.strftime("run_%Y%m%d_%H%M%S", time.gmtime()))
    ap.add_argument("--bag-root", default="bags")
    ap.add_argument("--figures", action="store_true", help="write the paper-style figures next to the bag")
    ap.add_argument("--timeout", type=float, default=600.0)
    ap.add_argument("--no-auth", action="store_true",
                    help="no run key: commands and estimates unauthenticated (coop_common.auth)")
    ap.add_argument("--realtime-priority", type=int, default=0,
                    help="SCHED_FIFO priority (1-99) for the sim and controllers; needs CAP_SYS_NICE; 0 = off")
    ap.add_argument("--interface", default="coop", choices=C.INTERFACES,
                    help="the command interface of the sim and the controllers: coop, or ros2_control (JointState in, "
                         "Float64MultiArray efforts out; needs --mode realtime, and runs without a run key)")
    ap.add_argument("--engine", default="builtin", choices=ENGINES,
                    help="the sim's physics: builtin (RK4 and grasp springs) or mujoco (MuJoCo, weld-constrained grasps)")
    ap.add_argument("--telemetry-batch", type=int, default=None, metavar="STEPS",
                    help="steps of telemetry per batch message (everything off the step path; the bag is the same); "
                         "default 1 in lockstep, about 100 batches/s in realtime")
    ap.add_argument("--pin", action=argparse.BooleanOptionalAction, default=None,
                    help="pin the sim to one CPU and the controllers to the others (each node's cpu_affinity); "
                         "default: pinned in realtime, not in lockstep")
    a = ap.parse_args(argv)
    try:
        a.trajectory = tr.parse(a.trajectory)
    except ValueError as exc:
        ap.error(f"--trajectory: {exc}")
    print(f"[graph] {a.law}{'/' + a.variant if a.variant else ''} on '{a.trajectory}', {a.duration} s, {a.mode} "
          f"@ {a.rate} Hz; {a.arms} arms ({a.topology}), {a.arms + 3} processes; logs in "
          f"{os.path.join(a.bag_root, a.name)}.logs/" + (f"; live view on ws://localhost:{a.live}" if a.live else ""))
    try:
        bag, codes, wall = run(a.law, a.variant, a.trajectory, a.duration, a.name, a.bag_root, a.mode, a.rate, True,
                               a.timeout, realtime_priority=a.realtime_priority, arms=a.arms, topology=a.topology,
                               hosts=a.hosts, faults=a.fault, object_sensor=a.object_sensor,
                               calibrate=not a.no_calibration, live=a.live, authenticate=not a.no_auth, pin=a.pin,
                               interface=a.interface, telemetry_batch=a.telemetry_batch, engine=a.engine)
    except netns.Unavailable as exc:
        print(f"[graph] --hosts netns is not available here: {exc}", file=sys.stderr)
        return 2
    except (GraphConfigError, ValueError) as exc:
        print(f"[graph] refused: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"[graph] interrupted; all nodes stopped. Logs: {os.path.join(a.bag_root, a.name)}.logs/", file=sys.stderr)
        return 130
    print(f"[graph] finished in {wall:.1f} s wall; exit codes {codes}")
    if not os.path.exists(os.path.join(bag, "metadata.yaml")):
        print(f"[graph] no complete bag; read the logs in {bag}.logs/", file=sys.stderr)
        return 1
    from coop_analysis.cli import summary_text
    from coop_analysis.metrics import load_bag, summarize
    try:
        loaded = load_bag(bag)
    except ValueError as exc:                 # e.g. the sim refused its parameters: nothing ran
        print(f"[graph] the bag holds no run ({exc}); read the logs in {bag}.logs/", file=sys.stderr)
        return codes.get("sim") or C.Exit.FAILED
    s = summarize(loaded)
    expected = int(round(a.duration * a.rate))
    steps = (s.get("timing") or {}).get("sim_steps")
    problems = [f"{n} exited with {c}" for n, c in codes.items() if n != "graph" and c not in (0, None)]
    problems += [codes["graph"]] if "graph" in codes else []
    problems += [f"the sim ran {steps} of {expected} steps"] if steps is not None and steps < expected else []
    if problems:
        print(f"[graph] INCOMPLETE RUN ({'; '.join(problems)}): the summary below covers only what was recorded; "
              f"logs in {bag}.logs/", file=sys.stderr)
    print(summary_text(a.name + (" (INCOMPLETE)" if problems else ""), s))
    print(f"bag: {bag}")
    if a.figures:
        from coop_analysis.plots import all_figures
        for p in all_figures([loaded], [a.name], bag + ".figures"):
            print(f"figure: {p}")
        from coop_analysis.animate import animate                  # a short GIF of the first 4 s at double speed
        gif = os.path.join(bag + ".figures", "animation.gif")
        print(f"animation: {animate(loaded, gif, 12.5, 2.0, 0.0, 4.0, a.name)}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
