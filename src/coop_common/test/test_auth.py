"""auth.py: run keys and the MACs of commands and estimates (no ROS)."""
import os
import stat

import numpy as np
import pytest

from coop_common import auth
from coop_common.auth import AuthError, create_key, load_key

RUN = "r" * 32
NAMES = ["arm1_joint1", "arm1_joint2", "arm1_joint3"]


def key_file(tmp_path, name="run.key"):
    return create_key(str(tmp_path / name))


def test_a_new_key_is_owner_only_random_and_never_overwritten(tmp_path):
    a = key_file(tmp_path, "a.key")
    b = key_file(tmp_path, "b.key")
    assert stat.S_IMODE(os.stat(a).st_mode) == 0o600
    assert len(load_key(a)) == auth.KEY_BYTES and load_key(a) != load_key(b)
    with pytest.raises(AuthError, match="exists"):
        create_key(a)


@pytest.mark.parametrize("mode, text, why", [
    (0o644, "00" * 32, "group or others"),
    (0o600, "zz" * 32, "not a hex key"),
    (0o600, "00" * 16, "16 bytes, expected 32"),
])
def test_a_key_file_that_others_can_read_or_that_is_malformed_is_refused(tmp_path, mode, text, why):
    p = tmp_path / "k"
    p.write_text(text)
    os.chmod(p, mode)
    with pytest.raises(AuthError, match=why):
        load_key(str(p))


def test_a_missing_key_file_or_a_folder_is_refused(tmp_path):
    with pytest.raises(AuthError, match="No such file"):
        load_key(str(tmp_path / "none"))
    with pytest.raises(AuthError, match="not a regular file"):
        load_key(str(tmp_path))


def test_a_command_mac_covers_run_instance_stamp_names_and_every_effort(tmp_path):
    a = auth.from_file(key_file(tmp_path))
    args = (RUN, 7, 4_000_000, NAMES, [1.0, 2.0, 3.0])
    mac = a.command_mac(*args)
    assert len(mac) == auth.MAC_BYTES and a.verify(a.command_mac(*args), mac)
    changed = [("s" * 32, 7, 4_000_000, NAMES, [1.0, 2.0, 3.0]), (RUN, 8, 4_000_000, NAMES, [1.0, 2.0, 3.0]),
               (RUN, 7, 8_000_000, NAMES, [1.0, 2.0, 3.0]), (RUN, 7, 4_000_000, NAMES[::-1], [1.0, 2.0, 3.0])]
    changed += [(RUN, 7, 4_000_000, NAMES, np.add([1.0, 2.0, 3.0], np.eye(3)[j] * 1e-12)) for j in range(3)]
    for c in changed:
        assert not a.verify(a.command_mac(*c), mac)
    other = auth.from_file(key_file(tmp_path, "other.key"))
    assert not other.verify(other.command_mac(*args), mac)
    assert a.rejected == len(changed) and other.rejected == 1


def test_an_estimate_mac_covers_run_instance_arm_step_and_the_three_arrays(tmp_path):
    a = auth.from_file(key_file(tmp_path))
    pose, rate, base = [0.1, 0.2, 0.3], [0.0, 0.0, 0.0], [1.0, 2.0]
    mac = a.estimate_mac(RUN, 7, 2, 10, pose, rate, base)
    for c in [("s" * 32, 7, 2, 10, pose, rate, base), (RUN, 9, 2, 10, pose, rate, base),
              (RUN, 7, 1, 10, pose, rate, base), (RUN, 7, 2, 11, pose, rate, base),
              (RUN, 7, 2, 10, [0.1, 0.2, 0.4], rate, base), (RUN, 7, 2, 10, pose, [0, 0, 1e-9], base),
              (RUN, 7, 2, 10, pose, rate, [1.0, 2.5])]:
        assert not a.verify(a.estimate_mac(*c), mac)
    assert a.verify(a.estimate_mac(RUN, 7, 2, 10, pose, rate, base), mac)
    assert a.command_mac(RUN, 7, 10, [], []) != a.estimate_mac(RUN, 7, 0, 10, [], [], [])   # separate domains


def test_without_a_key_nothing_is_signed_and_everything_verifies():
    a = auth.from_file("")
    assert not a.enabled and a.command_mac(RUN, 7, 0, NAMES, [1, 2, 3]) == b"" and a.verify(b"", b"x")


def test_the_coop_key_command_writes_a_key_once_and_refuses_in_one_line(tmp_path, capsys):
    p = str(tmp_path / "run.key")
    assert auth.main([p]) == 0 and len(load_key(p)) == auth.KEY_BYTES
    assert auth.main([p]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("coop_key: key file") and "never overwritten" in err[0]
