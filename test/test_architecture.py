"""The package graph the design promises (docs/architecture.md): the contract depends on no node
package, the controller and the recorder never on the simulator, the cores import without rclpy, and
node files stay thin shells."""
import ast
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SRC = os.path.join(ROOT, "src")
NODE_PKGS = ("coop_plant_sim", "coop_annr_controller", "coop_recorder", "coop_viewer", "coop_analysis", "coop_batch",
             "coop_bringup")
PY_PKGS = ("coop_common",) + NODE_PKGS + ("coop_system_tests",)
# coop_system_tests' tests are the repository's test/ (its setup.cfg points colcon's pytest there) and conftest.py;
# the modules of test/ and bench/ they import are local, not dependencies
SYSTEM_TESTS = [os.path.join(ROOT, "conftest.py")] + [os.path.join(ROOT, "test", f) for f in os.listdir(
    os.path.join(ROOT, "test")) if f.endswith(".py")]
LOCAL_MODULES = {os.path.splitext(f)[0] for d in ("test", "bench") for f in os.listdir(os.path.join(ROOT, d))}


def imports_of(path):
    out = set()
    for node in ast.walk(ast.parse(open(path).read())):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module.split(".")[0])
    return out


def py_files(*parts):
    base = os.path.join(SRC, *parts)
    return [os.path.join(d, f) for d, _, fs in os.walk(base) for f in fs if f.endswith(".py")]


def exec_depends(pkg):
    return {e.text for e in ET.parse(os.path.join(SRC, pkg, "package.xml")).getroot().iter("exec_depend")}


@pytest.mark.parametrize("pkg,forbidden", [
    ("coop_common", set(NODE_PKGS)),
    ("coop_annr_controller", set(NODE_PKGS) - {"coop_annr_controller"}),
    ("coop_plant_sim", set(NODE_PKGS) - {"coop_plant_sim"}),
    ("coop_recorder", set(NODE_PKGS) - {"coop_recorder"}),
    ("coop_viewer", set(NODE_PKGS) - {"coop_viewer"}),
    ("coop_analysis", {"coop_annr_controller", "coop_viewer", "coop_batch", "coop_bringup"}),
    ("coop_batch", {"coop_viewer", "coop_bringup"}),
])
def test_dependency_rule(pkg, forbidden):
    """The layers: the contract under everything; the node packages (sim, controller, recorder, viewer) on the contract
    only; analysis on the recorder's bag I/O; batch on the cores and analysis; bring-up on top."""
    files = py_files(pkg, pkg)
    assert files
    bad = {os.path.relpath(f, SRC): sorted(imports_of(f) & forbidden) for f in files if imports_of(f) & forbidden}
    assert not bad


def _module_imports(pkg, path):
    """The modules of src/ that one module imports (relative and absolute, also inside functions)."""
    out = set()
    for node in ast.walk(ast.parse(open(path).read())):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            out |= {f"{pkg}.{node.module}"} if node.module else {f"{pkg}.{a.name}" for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in PY_PKGS:
            out |= {node.module} if "." in node.module else {f"{node.module}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] in PY_PKGS and "." in a.name}
    return out


def test_no_module_imports_a_module_that_imports_it_back():
    graph = {}
    for pkg in PY_PKGS:
        for f in py_files(pkg, pkg):
            mod = f"{pkg}.{os.path.splitext(os.path.basename(f))[0]}"
            graph[mod] = _module_imports(pkg, f) - {mod}

    def on_a_cycle(start):
        seen = set()
        todo = list(graph[start])
        while todo:
            m = todo.pop()
            if m == start:
                return True
            if m not in seen:
                seen.add(m)
                todo.extend(graph.get(m, ()))
        return False
    assert sorted(m for m in graph if on_a_cycle(m)) == []


CORES = ["coop_common.contract", "coop_common.defaults", "coop_common.exchange", "coop_common.spec",
         "coop_plant_sim.dynamics", "coop_plant_sim.params", "coop_plant_sim.plant", "coop_plant_sim.stepper",
         "coop_plant_sim.linear", "coop_annr_controller.annr", "coop_annr_controller.pid", "coop_annr_controller.erc",
         "coop_annr_controller.kinematics", "coop_annr_controller.trajectory", "coop_annr_controller.factory",
         "coop_annr_controller.laws", "coop_annr_controller.calibration", "coop_plant_sim.tracker",
         "coop_analysis.metrics", "coop_analysis.sections", "coop_batch.sweeps", "coop_analysis.animate",
         "coop_annr_controller.loop", "coop_batch.batch",
         "coop_plant_sim.frames", "coop_annr_controller.annr_kernel", "coop_common.view", "coop_viewer.live",
         "coop_analysis.tfcheck", "coop_plant_sim.rigid_body_check", "coop_common.diagnostics",
         "coop_plant_sim.health", "coop_annr_controller.health", "coop_recorder.health", "coop_viewer.health",
         "coop_common.telemetry", "coop_plant_sim.engines", "coop_plant_sim.mujoco_plant", "coop_common.aot",
         "coop_plant_sim.kernels", "coop_annr_controller.kernels"]
BLOCK = """
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split('.')[0] in {'rclpy', 'rcl_interfaces', 'sensor_msgs', 'geometry_msgs', 'coop_msgs',
                                  'builtin_interfaces', 'std_msgs'}:
            raise ImportError('blocked: ' + name)
sys.meta_path.insert(0, Block())
import importlib
for m in sys.argv[1:]:
    importlib.import_module(m)
print('ok', len(sys.argv) - 1)
"""


def test_cores_import_without_rclpy():
    p = subprocess.run([sys.executable, "-c", BLOCK, *CORES], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stdout.strip() == f"ok {len(CORES)}", p.stderr[-2000:]


def test_the_block_is_real():
    p = subprocess.run([sys.executable, "-c", BLOCK, "coop_common.messages"], capture_output=True, text=True, timeout=60)
    assert p.returncode != 0 and "blocked" in p.stderr


def test_node_files_read_as_wiring():
    nodes = [f for f in py_files() if f.endswith("_node.py")]
    assert sorted(os.path.basename(f) for f in nodes) == ["controller_node.py", "recorder_node.py", "sim_node.py",
                                                          "tracker_node.py", "viewer_node.py"]
    dense = {os.path.relpath(f, SRC): sum(1 for line in open(f) if len(line.rstrip("\n")) > 110) for f in nodes}
    assert max(dense.values()) <= 5, dense          # one statement per line: a node reads as its wiring


def test_the_flow_window_fits_inside_every_writer_history():
    """The lockstep sim may run FLOW_WINDOW steps ahead of the recorder; each per-step writer (sim, controllers) keeps
    WRITER_DEPTH samples: the window must stay inside every history (coop_common.flow)."""
    from coop_common import qos
    from coop_common.flow import FLOW_WINDOW, PROGRESS_EVERY, WRITER_DEPTH
    assert PROGRESS_EVERY < FLOW_WINDOW < WRITER_DEPTH == qos.STEP.depth < qos.RECORD.depth


ROSDEP_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "numba": "python3-numba-pip", "yaml": "python3-yaml",
               "matplotlib": "python3-matplotlib", "mcap": "python3-mcap-pip",
               "mcap_ros2": "python3-mcap-ros2-support-pip", "rosbags": "python3-rosbags-pip",
               "dask": "python3-dask-pip", "distributed": "python3-distributed-pip", "pandas": "python3-pandas",
               "pyarrow": "python3-pyarrow-pip", "tqdm": "python3-tqdm", "foxglove": "python3-foxglove-sdk-pip"}


ROSDEP_KEYS.update({"PIL": "python3-pil", "pytest": "python3-pytest", "pinocchio": "pinocchio",
                    "websockets": "python3-websockets", "mujoco": "python3-mujoco-pip"})
INDIRECT = {"coop_batch": {"python3-pyarrow-pip"}}     # pandas' parquet engine: used, never imported by name


def _third_party(pkg, sub):
    files = SYSTEM_TESTS if (pkg, sub) == ("coop_system_tests", "test") else py_files(pkg, sub)
    imported = set().union(*(imports_of(f) for f in files)) - LOCAL_MODULES
    return {ROSDEP_KEYS.get(m, m) for m in imported - set(sys.stdlib_module_names) - {pkg, "__future__"}}


def _depends(pkg, tag):
    return [e.text for e in ET.parse(os.path.join(SRC, pkg, "package.xml")).getroot().iter(tag)]


@pytest.mark.parametrize("pkg", PY_PKGS)
def test_package_xml_lists_exactly_what_the_package_imports(pkg):
    """exec_depend: every module the package imports outside the standard library, by its rosdep key (ROS packages by
    name), and nothing else; test_depend: what its tests import beyond that, pytest included. PyPI-only keys are
    defined in rosdep/coop_annr.yaml; setup.py's tests_require makes `colcon test` run the package's tests."""
    import yaml
    run = _third_party(pkg, pkg) | INDIRECT.get(pkg, set())
    test = (_third_party(pkg, "test") | {"python3-pytest"}) - run
    exec_deps, test_deps = _depends(pkg, "exec_depend"), _depends(pkg, "test_depend")
    assert len(set(exec_deps)) == len(exec_deps) and len(set(test_deps)) == len(test_deps)
    assert set(exec_deps) == run, f"{pkg}: lacks {sorted(run - set(exec_deps))}, extra {sorted(set(exec_deps) - run)}"
    assert set(test_deps) == test, f"{pkg}: lacks {sorted(test - set(test_deps))}, extra {sorted(set(test_deps) - test)}"
    defined = set(yaml.safe_load(open(os.path.join(ROOT, "rosdep", "coop_annr.yaml"))))
    assert {d for d in exec_deps + test_deps if d.endswith("-pip")} <= defined
    assert 'tests_require=["pytest"]' in open(os.path.join(SRC, pkg, "setup.py")).read()


def test_the_recorder_needs_only_rclpy_mcap_the_interfaces_and_the_contract():
    """A machine that only records pulls in no simulation core, plotting, Dask or Foxglove (YAML for metadata.yaml)."""
    assert set(_depends("coop_recorder", "exec_depend")) == {"rclpy", "python3-mcap-pip", "python3-yaml", "coop_msgs",
                                                              "coop_common"}


@pytest.mark.xdist_group("colcon")                 # one build/ and log/ in the workspace
def test_colcon_test_runs_the_package_tests(tmp_path):
    """`colcon test` finds and runs a package's pytest suite (it ran 0 tests without tests_require)."""
    import shutil
    if not shutil.which("colcon"):
        pytest.skip("colcon is not installed")
    r = subprocess.run(["colcon", "test", "--packages-select", "coop_annr_controller", "--test-result-base", str(tmp_path),
                        "--event-handlers", "console_direct-"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    r = subprocess.run(["colcon", "test-result", "--test-result-base", str(tmp_path)], capture_output=True, text=True,
                       timeout=60)
    summary = r.stdout.strip().splitlines()[-1]
    n = int(summary.split("Summary: ")[1].split(" tests")[0])
    assert n > 20 and "0 failures" in summary and "0 errors" in summary, r.stdout


@pytest.mark.xdist_group("colcon")                 # one build/ and log/ in the workspace
def test_colcon_test_collects_every_graph_level_test_too(tmp_path):
    """coop_system_tests makes `colcon test` run the top-level test/ as well: colcon's pytest, in that package,
    collects exactly the tests `make test` collects there (collect only: running them twice would double the suite)."""
    import re
    import shutil
    if not shutil.which("colcon"):
        pytest.skip("colcon is not installed")
    r = subprocess.run(["colcon", "test", "--packages-select", "coop_system_tests", "--test-result-base", str(tmp_path),
                        "--event-handlers", "console_direct+", "--pytest-args", "--collect-only", "-q"], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, (r.stdout[-3000:], r.stderr[-2000:])
    colcon = int(re.search(r"(\d+) tests? collected", r.stdout).group(1))
    here = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "test"], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    direct = int(re.search(r"(\d+) tests? collected", here.stdout).group(1))
    assert colcon == direct > 100, (colcon, direct, r.stdout[-2000:])
