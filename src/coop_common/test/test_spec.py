"""spec.py: one validation for every parameter."""
import math
from dataclasses import dataclass, field

import pytest

from coop_common.spec import ParameterError, Spec, check_all, doc, specs_of


@pytest.mark.parametrize("spec,value,match", [
    (Spec("rate", 250.0, "", lo=0.0, lo_open=True), -5.0, "> 0"),
    (Spec("rate", 250.0, "", lo=0.0, lo_open=True), -1, "> 0"),               # an integer -1 too
    (Spec("rate", 250.0, "", lo=0.0, lo_open=True), 0, "> 0"),
    (Spec("rate", 250.0, ""), "fast", "number"),
    (Spec("d", 15.0, ""), math.nan, "finite"),
    (Spec("d", 15.0, ""), math.inf, "finite"),
    (Spec("d", 15.0, ""), True, "number"),
    (Spec("n", 3, "", lo=1), 0, ">= 1"),
    (Spec("n", 3, "", lo=1), 2.5, "integer"),
    (Spec("m", "lockstep", "", choices=("lockstep", "realtime")), "fast", "one of"),
    (Spec("g", [1.0, 2.0, 3.0], "", lo=0.0), [1.0, -2.0, 3.0], ">= 0"),
    (Spec("g", [1.0, 2.0, 3.0], ""), [1.0, 2.0], "needs 3"),
    (Spec("g", [1.0, 2.0, 3.0], ""), [1.0, math.nan, 3.0], "finite"),
    (Spec("g", [1.0, 2.0, 3.0], ""), "1,2,3", "list"),
    (Spec("b", True, ""), 1, "true or false"),
])
def test_bad_values_are_refused_with_the_name_and_the_rule(spec, value, match):
    with pytest.raises(ParameterError, match=match) as exc:
        spec.check(value)
    assert f"'{spec.name}'" in str(exc.value)


def test_good_values_are_coerced():
    assert Spec("rate", 250.0, "").check(500) == 500.0 and isinstance(Spec("rate", 250.0, "").check(500), float)
    assert Spec("g", [1.0, 2.0], "").check([3, 4]) == (3.0, 4.0)
    assert Spec("p", [2], "", length=-1, elem="int").check([3, 4, 5]) == (3, 4, 5)
    assert Spec("o", [], "", length=2, optional=True, elem="float").check([]) == ()


@dataclass
class Gains:
    K: tuple = field(default=(1.0, 2.0), metadata=doc("a gain", "N/m", lo=0.0))
    off: bool = field(default=False, metadata=doc("a switch"))
    hidden: int = 3


def test_specs_from_dataclass_fields():
    specs = specs_of(Gains(K=(5.0, 6.0)), "gains.")
    assert [s.name for s in specs] == ["gains.K", "gains.off"]               # undocumented fields are not parameters
    assert specs[0].default == [5.0, 6.0] and specs[0].unit == "N/m" and specs[0].full_description() == "a gain [N/m]"
    assert check_all(specs, {"gains.K": [1, 2]}) == {"gains.K": (1.0, 2.0)}
    with pytest.raises(ParameterError, match="valid"):
        check_all(specs, {"gains.k": [1, 2]})
