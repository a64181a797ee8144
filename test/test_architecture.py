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
NODE_PKGS = ("coop_plant_sim", "coop_annr_controller", "coop_analysis")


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


@pytest.mark.parametrize("files,forbidden", [
    (py_files("coop_common"), set(NODE_PKGS)),
    (py_files("coop_annr_controller"), {"coop_plant_sim", "coop_analysis"}),
    ([os.path.join(SRC, "coop_analysis", "coop_analysis", n) for n in ("recorder_node.py", "viewer_node.py", "live.py")],
     {"coop_plant_sim", "coop_annr_controller"}),
    (py_files("coop_plant_sim"), {"coop_annr_controller", "coop_analysis"}),
])
def test_dependency_rule(files, forbidden):
    assert files
    bad = {os.path.relpath(f, SRC): sorted(imports_of(f) & forbidden) for f in files if imports_of(f) & forbidden}
    assert not bad


def test_package_xml_declares_the_graph():
    assert not exec_depends("coop_common") & set(NODE_PKGS)
    assert "coop_plant_sim" not in exec_depends("coop_annr_controller")
    for pkg in NODE_PKGS:
        assert "coop_common" in exec_depends(pkg), pkg


CORES = ["coop_common.contract", "coop_common.defaults", "coop_common.exchange", "coop_common.spec",
         "coop_plant_sim.dynamics", "coop_plant_sim.params", "coop_plant_sim.plant", "coop_plant_sim.stepper",
         "coop_plant_sim.linear", "coop_annr_controller.annr", "coop_annr_controller.pid", "coop_annr_controller.erc",
         "coop_annr_controller.kinematics", "coop_annr_controller.trajectory", "coop_annr_controller.factory",
         "coop_annr_controller.laws", "coop_annr_controller.calibration", "coop_plant_sim.tracker",
         "coop_analysis.metrics", "coop_analysis.sections", "coop_analysis.sweeps", "coop_analysis.animate",
         "coop_plant_sim.frames", "coop_annr_controller.annr_kernel", "coop_common.view", "coop_analysis.live",
         "coop_analysis.tfcheck"]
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


def test_node_files_are_thin_shells():
    nodes = [f for f in py_files() if f.endswith("_node.py")]
    assert sorted(os.path.basename(f) for f in nodes) == ["controller_node.py", "recorder_node.py", "sim_node.py",
                                                          "tracker_node.py", "viewer_node.py"]
    sizes = {os.path.relpath(f, SRC): sum(1 for _ in open(f)) for f in nodes}
    assert max(sizes.values()) <= 200, sizes


def test_the_flow_window_fits_inside_every_writer_history():
    """The lockstep sim may run FLOW_WINDOW steps ahead of the recorder; each per-step writer (sim, controllers) keeps
    WRITER_DEPTH samples: the window must stay inside every history (coop_common.flow)."""
    from coop_annr_controller.controller_node import QOS as CONTROLLER_QOS
    from coop_common.flow import FLOW_WINDOW, PROGRESS_EVERY, WRITER_DEPTH
    from coop_plant_sim.sim_node import STATE_QOS
    assert PROGRESS_EVERY < FLOW_WINDOW < WRITER_DEPTH == STATE_QOS.depth == CONTROLLER_QOS.depth


ROSDEP_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "numba": "python3-numba-pip", "yaml": "python3-yaml",
               "matplotlib": "python3-matplotlib", "mcap": "python3-mcap-pip",
               "mcap_ros2": "python3-mcap-ros2-support-pip", "rosbags": "python3-rosbags-pip",
               "dask": "python3-dask-pip", "distributed": "python3-distributed-pip", "pandas": "python3-pandas",
               "pyarrow": "python3-pyarrow-pip", "tqdm": "python3-tqdm", "foxglove": "python3-foxglove-sdk-pip"}


@pytest.mark.parametrize("pkg", ["coop_common", "coop_plant_sim", "coop_annr_controller", "coop_analysis"])
def test_package_xml_lists_every_run_dependency_with_a_rosdep_key(pkg):
    """every module a package imports outside the standard library is an exec_depend of that
    package, by its rosdep key (ROS packages by name); PyPI-only keys are defined in rosdep/coop_annr.yaml;
    pytest is a test_depend and setup.py's tests_require, so `colcon test` runs the package's tests."""
    import yaml
    imported = set().union(*(imports_of(f) for f in py_files(pkg, pkg)))
    third = {m for m in imported - set(sys.stdlib_module_names) - {pkg, "__future__"}}
    want = {ROSDEP_KEYS.get(m, m) for m in third}
    deps = exec_depends(pkg)
    assert not want - deps, f"{pkg}: imports {sorted(third)}; package.xml lacks {sorted(want - deps)}"
    defined = set(yaml.safe_load(open(os.path.join(ROOT, "rosdep", "coop_annr.yaml"))))
    assert {d for d in deps if d.endswith("-pip")} <= defined
    root = ET.parse(os.path.join(SRC, pkg, "package.xml")).getroot()
    assert "python3-pytest" in {e.text for e in root.iter("test_depend")}
    assert 'tests_require=["pytest"]' in open(os.path.join(SRC, pkg, "setup.py")).read()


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
