from coop_common import diagnostics as D


def test_rises_counts_from_zero_then_from_the_last_call():
    r = D.Rises()
    assert r(rejected=2, clipped=0) == {"rejected": 2}
    assert r(rejected=2, clipped=0) == {}
    assert r(rejected=5, clipped=1) == {"rejected": 3, "clipped": 1}
    assert D.rose({"rejected": 3, "clipped_commands": 1}) == "3 rejected, 1 clipped commands since the last report"
    assert D.rose({}) == ""


def test_values_are_strings_as_key_value_carries_them():
    rep = D.report("n: x", "arm1", D.OK, "fine", flag=True, share=0.123456789, step=12, mode="realtime")
    assert rep.values == (("flag", "true"), ("share", "0.123457"), ("step", "12"), ("mode", "realtime"))
    assert (D.OK, D.WARN, D.ERROR, D.STALE) == (0, 1, 2, 3)
