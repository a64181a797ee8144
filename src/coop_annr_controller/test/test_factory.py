"""factory.py: law/variant selection, gain validation against the gain specs."""
import pytest

from coop_annr_controller.factory import gain_specs, make_controller
from coop_common.spec import ParameterError


def test_gain_specs_come_from_the_gains_dataclasses():
    annr = {s.name: s for s in gain_specs("annr", "working")}
    assert annr["gains.K_P"].default == [8000.0, 8000.0, 3000.0] and annr["gains.K_P"].lo == 0.0
    assert annr["gains.w1_damping"].default == 0.05                       # the working variant's value
    assert {s.name: s for s in gain_specs("annr", "literal")}["gains.w1_damping"].default == 0.0
    assert all(s.description for s in annr.values())
    assert sorted(s.name for s in gain_specs("pid")) == ["gains.K_D", "gains.K_I", "gains.K_P"]
    f_d = {s.name: s.default for s in gain_specs("erc")}["gains.f_d"]     # each of 2 arms carries half the weight
    assert f_d == pytest.approx([0.0, -1.5 * 9.8 / 2, 0.0], abs=1e-12)      # of the 1.5 kg disc (Sec. 4.2)


@pytest.mark.parametrize("args,match", [(("annr", "working", {"K_Q": 1}), "unknown annr gain"),
                                        (("annr", "working", {"K_P": [1.0, 2.0]}), "needs 3"),
                                        (("annr", "working", {"eta": -0.1}), ">= 0"),
                                        (("annr", "working", {"rbf_width": 0.0}), "> 0"),
                                        (("pid", "", {"K_P": [1.0, float("nan"), 1.0]}), "finite"),
                                        (("annr", "magic", {}), "variants"),
                                        (("pid", "literal", {}), "variants"),
                                        (("lqr", "", {}), "unknown law")])
def test_bad_laws_variants_and_gains_are_refused(args, match):
    with pytest.raises(ParameterError, match=match):
        make_controller(1, *args)


def test_unknown_arm_has_no_defaults():
    with pytest.raises(ValueError, match="arm 7"):
        make_controller(7)                # the layouts go up to 6 arms (coop_common.defaults)


def test_integer_gains_are_accepted_as_floats():
    c = make_controller(1, "pid", "", {"K_P": [3000, 3000, 3000]})
    assert c.KP.dtype.kind == "f" and c.KP.tolist() == [3000.0] * 3
