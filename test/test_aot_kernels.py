"""The installed kernels: the build compiled them ahead of time (a node imports no numba), only an extension built
from the sources beside it is loaded, and the compiled plant and laws give the closed loop bit for bit what numba's
JIT gives."""
import json
import os
import shutil
import subprocess
import sys

import pytest
from ament_index_python.packages import get_package_prefix

from coop_common import aot

ENV = {k: v for k, v in os.environ.items() if k not in aot.OFF_ENV}
# scripts/bootstrap.sh compiles the kernels after its colcon build, then marks the install as built; a workspace
# built by a plain `colcon build` runs numba's JIT (README), and the tests of the compiled path do not apply to it
INSTALL = os.path.dirname(get_package_prefix("coop_plant_sim"))
compiled_install = pytest.mark.skipif(not os.path.exists(os.path.join(INSTALL, ".coop_src_hash")),
                                      reason="not built by scripts/bootstrap.sh: no compiled kernels, numba's JIT")
# a short closed loop of every ANNR variant (both RBF kernels), PID and ERC: the final plant state and each arm's
# adapted parameters, exactly (repr of the floats)
LOOP = """
import json, sys
from coop_batch.batch import Scenario, run
from coop_plant_sim.kernels import KERNELS as PLANT
from coop_annr_controller.kernels import KERNELS as LAW
out = {"compiled": [PLANT.compiled is not None, LAW.compiled is not None]}
for law, variant in (("annr", "working"), ("annr", "literal"), ("annr", "learning"), ("pid", ""), ("erc", "")):
    plant, ctrls, _ = run(Scenario(law=law, variant=variant, duration=0.6), record=False)
    out[law + variant] = [repr(v) for v in plant.y] + [repr(float(v)) for c in ctrls
                                                       for v in getattr(c, "theta", [])]
print(json.dumps(out))
"""
NODE_IMPORTS = ("import sys; import coop_plant_sim.sim_node, coop_annr_controller.controller_node; "
                "print('numba' in sys.modules)")


def _loop(**env):
    p = subprocess.run([sys.executable, "-c", LOOP], capture_output=True, text=True, timeout=240, env=dict(ENV, **env))
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout.splitlines()[-1])


@compiled_install
def test_the_nodes_start_on_the_compiled_kernels_without_numba():
    p = subprocess.run([sys.executable, "-c", NODE_IMPORTS], capture_output=True, text=True, timeout=120, env=ENV)
    assert p.stdout.strip() == "False", p.stderr[-2000:]


@compiled_install
def test_the_compiled_kernels_give_the_closed_loop_bit_for_bit_as_the_jit():
    compiled = _loop()
    jit = _loop(COOP_AOT="0")
    assert compiled.pop("compiled") == [True, True] and jit.pop("compiled") == [False, False]
    assert compiled == jit
    assert len(compiled["annrworking"]) == 18 + 2 * 9                  # 2 arms' state and both theta_B estimates


PROBE = ("import sys, numpy as np; from coop_plant_sim import dynamics; from coop_plant_sim.kernels import KERNELS; "
         "print(KERNELS.compiled is not None, 'numba' in sys.modules, dynamics.solve3(np.eye(3), [1, 2, 3]))")


def _probe(root, **env):
    e = dict(ENV)
    e.update(PYTHONPATH=root + os.pathsep + os.environ.get("PYTHONPATH", ""), **env)
    return subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120, env=e, cwd=root)


@compiled_install
def test_the_built_extension_is_loaded_without_numba_until_its_source_changes(tmp_path):
    """The installed coop_plant_sim (bootstrap built its extension), copied: it loads its extension and never
    imports numba; the environment switches turn it off; an edit of the kernel source leaves the extension
    unloaded, and the edited source runs under numba's JIT."""
    import coop_plant_sim
    pkg = tmp_path / "coop_plant_sim"
    shutil.copytree(os.path.dirname(coop_plant_sim.__file__), pkg, ignore=shutil.ignore_patterns("__pycache__"))
    assert [f.name.startswith(aot.PREFIX) for f in pkg.iterdir()].count(True) == 1, sorted(os.listdir(pkg))
    root = str(tmp_path)
    loaded = _probe(root)
    assert loaded.stdout.split() == ["True", "False", "[1.", "2.", "3.]"], loaded.stderr[-2000:]
    assert _probe(root, COOP_AOT="0").stdout.split()[:2] == ["False", "True"]
    assert _probe(root, NUMBA_DISABLE_JIT="1").stdout.split()[:2] == ["False", "True"]
    with open(pkg / "dynamics.py", "a") as f:
        f.write("# an edit after the build\n")
    stale = _probe(root)
    assert stale.stdout.split() == ["False", "True", "[1.", "2.", "3.]"], stale.stderr[-2000:]
