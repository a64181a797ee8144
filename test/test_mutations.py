"""The controller's unit tests catch a wrong law: the three mutations a review found surviving before
(scripts/mutate.py runs the full set, `make mutate`) are each killed by a unit test."""
import importlib.util
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
spec = importlib.util.spec_from_file_location("mutate", os.path.join(ROOT, "scripts", "mutate.py"))
mutate = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mutate)

NAMED = {  # (code on the line, mutation kind, the site's source)
    "w2 sign flipped": ("w2 = -(", "unary", None),
    "int e never integrated": ("int_e_new = int_e + dt * e", "drop", None),
    "w1 E doubled": ("tau = h_hat - J.T @ E - w1E + w2", "double", "h_hat - J.T @ E - w1E"),
}


@pytest.mark.parametrize("name", sorted(NAMED))
def test_named_mutant_is_killed(name):
    code, kind, site = NAMED[name]
    found = [m for m in mutate.mutants(os.path.join(mutate.PKG, "annr_kernel.py"))   # the law's arithmetic
             if code in m["code"] and m["kind"] == kind and (site is None or m["site"] == site)]
    assert len(found) == 1, [(m["line"], m["site"]) for m in found]
    assert "2.0 * w1E" in found[0]["source"] if name == "w1 E doubled" else True
    result = mutate.run_one(found[0])
    assert result["killed"] and result["how"] == "test failed", result


def test_the_unmutated_package_survives():
    """Control: the harness itself does not fail the tests (a broken copy would 'kill' every mutant)."""
    path = os.path.join(mutate.PKG, "annr_kernel.py")
    original = dict(file="annr_kernel.py", line=0, kind="none", site="", code="", source=open(path).read())
    assert mutate.run_one(original)["how"] == "survived"
