"""Network hosts for the graph: one Linux network namespace per node, joined by veth pairs to a
bridge of its own, so every message between nodes crosses a network as UDP (no shared memory), and link faults
can be injected per host with the tools this kernel has: iptables random drop (loss), `ip link set down/up`
(a link down for a while) and `tc tbf` (a bandwidth cap). No rclpy.

Names carry the runner's pid and a sequence number (`coop-<pid>s<seq>-<node>`, bridge `cb<pid>s<seq>`), so two
runs never collide, and a leftover of a killed runner (its pid is gone) is found and removed by the next one
(`cleanup_stale`). The subnet 10.213.0.0/24 lives only on that bridge: the bridge has no address in the root
namespace, so nothing is routed anywhere else, and two runs' bridges are separate L2 segments.
"""
from __future__ import annotations

import itertools
import os
import re
import shutil
import subprocess
import threading

PREFIX = "coop-"
SUBNET = "10.213.0"
_seq = itertools.count()


class Unavailable(RuntimeError):
    """This host cannot create network namespaces (one line, for the CLI and for skipping tests)."""


def _ip(*args, ns=None, check=True):
    """`ip [-n NS] ARGS` (an ip command, in the namespace NS if given)."""
    return _run(["ip"] + (["-n", ns] if ns else []) + list(args), check)


def _in(ns, *args, check=True):
    """Any command (iptables, tc) inside the namespace NS."""
    return _run(["ip", "netns", "exec", ns] + list(args), check)


def _run(cmd, check=True):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if check and r.returncode != 0:
        raise RuntimeError(f"`{' '.join(cmd)}` failed: {r.stderr.strip()}")
    return r.stdout


CAP_NET_ADMIN = 12     # linux/capability.h: links, addresses, qdiscs, iptables
CAP_SYS_ADMIN = 21     # the bind mount `ip netns add` makes under /run/netns


def has_capabilities(*caps) -> bool:
    """Does this process hold every capability in `caps` in its effective set (/proc/self/status CapEff)?"""
    with open("/proc/self/status") as f:
        eff = next(int(line.split()[1], 16) for line in f if line.startswith("CapEff:"))
    return all(eff >> c & 1 for c in caps)


def unavailable_reason() -> str | None:
    """Why the netns mode cannot run here, or None."""
    if shutil.which("ip") is None:
        return "the `ip` command (Debian package iproute2) is not installed"
    if not has_capabilities(CAP_NET_ADMIN, CAP_SYS_ADMIN):
        return "network namespaces need root (or CAP_NET_ADMIN); run as root or without --hosts netns"
    probe = f"{PREFIX}probe{os.getpid()}"
    r = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if r.returncode != 0:
        return f"`ip netns add` is refused here: {r.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
        return True
    except ProcessLookupError:
        return False
    except PermissionError:
        return True


def leftovers(only_dead=True) -> dict:
    """Namespaces and bridges of this module ({"netns": [...], "bridges": [...]}), those of dead runners only by
    default."""
    out = {"netns": [], "bridges": []}
    for line in subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout.splitlines():
        name = line.split()[0] if line.strip() else ""
        m = re.match(rf"{PREFIX}(\d+)s", name) or re.match(rf"{PREFIX}probe(\d+)$", name)
        if m and (not only_dead or not _alive(int(m.group(1)))):
            out["netns"].append(name)
    for line in subprocess.run(["ip", "-o", "link", "show", "type", "bridge"], capture_output=True,
                               text=True).stdout.splitlines():
        m = re.match(r"\d+: (cb(\d+)s[0-9a-f]+)[:@]", line)
        if m and (not only_dead or not _alive(int(m.group(2)))):
            out["bridges"].append(m.group(1))
    return out


def cleanup_stale() -> dict:
    """Remove what killed runners left behind; returns what was removed."""
    found = leftovers(only_dead=True)
    for ns in found["netns"]:
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)
    for br in found["bridges"]:
        subprocess.run(["ip", "link", "del", br], capture_output=True)
    return found


class Hosts:
    """One namespace ("host") per node name; `prefix(name)` runs a command on that host. Use as a context manager:
    everything is torn down on exit, whatever happened."""

    def __init__(self, names):
        reason = unavailable_reason()
        if reason:
            raise Unavailable(reason)
        self.removed_stale = cleanup_stale()
        tag = f"{os.getpid()}s{next(_seq):x}"
        self.bridge = f"cb{tag}"
        if len(self.bridge) > 15 or len(names) > 250:
            raise Unavailable(f"interface name {self.bridge} too long for Linux (15 characters)")
        self.ns = {n: f"{PREFIX}{tag}-{n}" for n in names}
        self.addr = {n: f"{SUBNET}.{i + 1}" for i, n in enumerate(names)}
        self._veth = {n: f"cv{tag}x{i:x}" for i, n in enumerate(names)}
        self.faults = []                     # what was injected, with wall times (for the bag's metadata)
        self._timers = []
        self.up = False

    def __enter__(self):
        try:
            _ip("link", "add", self.bridge, "type", "bridge")
            _ip("link", "set", self.bridge, "type", "bridge", "mcast_snooping", "0")   # DDS discovery is multicast
            _ip("link", "set", self.bridge, "up")
            for n, ns in self.ns.items():
                _ip("netns", "add", ns)
                host, peer = self._veth[n], self._veth[n] + "p"
                _ip("link", "add", host, "type", "veth", "peer", "name", peer)
                _ip("link", "set", peer, "netns", ns)
                _ip("link", "set", host, "master", self.bridge, "up")
                _ip("link", "set", peer, "name", "eth0", ns=ns)
                _ip("addr", "add", f"{self.addr[n]}/24", "dev", "eth0", ns=ns)
                _ip("link", "set", "eth0", "up", ns=ns)
                _ip("link", "set", "lo", "up", ns=ns)
                _ip("route", "add", "224.0.0.0/4", "dev", "eth0", ns=ns)
            self.up = True
        except BaseException:
            self.down()
            raise
        return self

    def __exit__(self, *exc):
        self.down()
        return False

    def down(self):
        for t in self._timers:
            t.cancel()
        for ns in self.ns.values():
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)     # its veth end goes with it
        subprocess.run(["ip", "link", "del", self.bridge], capture_output=True)
        for v in self._veth.values():
            subprocess.run(["ip", "link", "del", v], capture_output=True)
        self.up = False

    def traffic(self) -> dict:
        """Bytes and packets each host's link carried so far ({name: {rx_bytes, tx_bytes, rx_packets, ...}})."""
        import json
        out = {}
        for n, ns in self.ns.items():
            r = subprocess.run(["ip", "-n", ns, "-s", "-j", "link", "show", "eth0"], capture_output=True, text=True)
            try:
                st = json.loads(r.stdout)[0]["stats64"]
                out[n] = {f"{d}_{k}": st[d][k] for d in ("rx", "tx") for k in ("bytes", "packets", "dropped")}
            except (ValueError, KeyError, IndexError):
                out[n] = None
        return out

    def prefix(self, name) -> list:
        return ["ip", "netns", "exec", self.ns[name]]

    # -- faults ------------------------------------------------------------------------------------------------
    def loss(self, name, p: float):
        """Drop each packet into and out of `name`'s host with probability p (iptables statistic match)."""
        for chain in ("INPUT", "OUTPUT"):
            _in(self.ns[name], "iptables", "-A", chain, "-m", "statistic", "--mode", "random", "--probability",
                f"{p:.6f}", "-j", "DROP")
        self._note(name, "loss", p)

    def rate(self, name, rate: str):
        """Cap `name`'s link (egress) with a token bucket, e.g. rate '1mbit'."""
        _in(self.ns[name], "tc", "qdisc", "replace", "dev", "eth0", "root", "tbf", "rate", rate, "burst", "32kbit",
            "latency", "50ms")
        self._note(name, "rate", rate)

    def link_down(self, name, seconds: float):
        """Take `name`'s link down now, and up again after `seconds` (in a timer thread)."""
        ns = self.ns[name]
        _ip("link", "set", "eth0", "down", ns=ns)
        self._note(name, "down", seconds)

        def restore():
            if self.up:
                _ip("link", "set", "eth0", "up", ns=ns, check=False)
                _ip("route", "replace", "224.0.0.0/4", "dev", "eth0", ns=ns, check=False)   # down flushed it
                self._note(name, "up", seconds)
        t = threading.Timer(seconds, restore)
        t.daemon = True
        t.start()
        self._timers.append(t)

    def _note(self, name, kind, value):
        import time
        self.faults.append({"host": name, "fault": kind, "value": value, "wall_ns": time.time_ns()})


FAULT_RE = re.compile(r"^(?P<host>[a-z0-9_]+):(?P<kind>loss|down|rate)=(?P<value>[^@]+)(?:@(?P<at>[0-9.]+))?$")


def parse_fault(text: str) -> dict:
    """'arm2:loss=0.05' | 'arm2:down=0.2@3' (down 0.2 s once the sim reports t >= 3 s) | 'sim:rate=1mbit'."""
    m = FAULT_RE.match(text.strip())
    if not m:
        raise ValueError(f"--fault '{text}': expected HOST:loss=P, HOST:down=SECONDS[@T] or HOST:rate=RATE "
                         "(HOST: sim, recorder, arm<i>)")
    d = m.groupdict()
    if d["kind"] == "loss":
        d["value"] = float(d["value"])
        if not 0.0 <= d["value"] < 1.0:
            raise ValueError(f"--fault '{text}': loss must be in [0, 1)")
    elif d["kind"] == "down":
        d["value"] = float(d["value"])
        if d["value"] <= 0:
            raise ValueError(f"--fault '{text}': down needs a positive duration (s)")
    d["at"] = float(d["at"]) if d["at"] else 0.0
    d["node"] = d["host"] if d["host"] in ("sim", "recorder") else f"controller_{d['host']}"
    return d
