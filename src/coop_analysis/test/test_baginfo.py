"""baginfo.py: `ros2 bag info` right for every storage rosbags reads, a clear refusal otherwise."""
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from coop_analysis.baginfo import info_text


@pytest.mark.parametrize("plugin,storage,suffix", [(StoragePlugin.MCAP, "mcap", ".mcap"),
                                                   (StoragePlugin.SQLITE3, "sqlite3", ".db3")])
def test_bag_info_names_the_storage_and_files_the_bag_has(tmp_path, plugin, storage, suffix):
    ts = get_typestore(Stores.ROS2_JAZZY)
    String = ts.types["std_msgs/msg/String"]
    path = tmp_path / "b"
    with Writer(path, version=9, storage_plugin=plugin) as w:
        c = w.add_connection("/chatter", String.__msgtype__, typestore=ts)
        for i in range(3):
            w.write(c, 1_000_000_000 + i * 500_000_000, ts.serialize_cdr(String(data=f"m{i}"), String.__msgtype__))
    text = info_text(str(path))
    assert f"Storage id:        {storage}\n" in text and f"Files:             b{suffix}\n" in text, text
    assert "Duration:          1.000000001s" in text and "Messages:          3" in text, text
    assert "  Topic: /chatter | Type: std_msgs/msg/String | Count: 3 | Serialization Format: cdr" in text, text


def test_a_folder_that_is_no_bag_is_refused_in_one_line(tmp_path):
    with pytest.raises(ValueError, match=r"cannot read .* with rosbags"):
        info_text(str(tmp_path))
