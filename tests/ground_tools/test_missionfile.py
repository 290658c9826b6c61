import json
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ground_tools.missionfile import MissionFileError, load_mission

WPL = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t-35.363262\t149.165237\t584.0\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10.0\t1
2\t0\t3\t16\t2.0\t1.5\t0\t90\t-35.362\t149.166\t15.0\t1
3\t0\t3\t21\t0\t0\t0\t0\t0\t0\t0\t1
"""

PLAN = {
    "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
    "mission": {
        "plannedHomePosition": [47.3977, 8.5456, 488.0],
        "items": [
            {"type": "SimpleItem", "command": 22, "frame": 3, "autoContinue": True,
             "params": [0, 0, 0, None, 0, 0, 10]},
            {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True,
             "params": [0, 0, 0, None, 47.3980, 8.5460, 12]},
            {"type": "SimpleItem", "command": 20, "frame": 2, "autoContinue": True,
             "params": [0, 0, 0, 0, 0, 0, 0]},
        ],
    },
}


def test_wpl_110_as_mavproxy_saves_it(tmp_path):
    f = tmp_path / "m.txt"
    f.write_text(WPL)
    m = load_mission(f)
    assert m.home == pytest.approx((-35.363262, 149.165237, 584.0))
    assert [i.command for i in m.items] == [22, 16, 21]
    assert [i.seq for i in m.items] == [1, 2, 3]
    wp = m.items[1]
    assert (wp.x, wp.y, wp.z) == (-353620000, 1491660000, 15.0)
    assert (wp.param1, wp.param2, wp.param4) == (2.0, 1.5, 90.0)
    assert wp.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT


def test_qgc_plan(tmp_path):
    f = tmp_path / "m.plan"
    f.write_text(json.dumps(PLAN))
    m = load_mission(f)
    assert m.home == (47.3977, 8.5456, 488.0)
    assert [i.command for i in m.items] == [22, 16, 20]
    assert math.isnan(m.items[0].param4)  # QGC writes NaN ("null") for "unchanged" yaw
    assert m.items[1].x == 473980000 and m.items[1].z == 12.0


@pytest.mark.parametrize("text, words", [
    ("hello", "neither"),
    ("{\"mission\": 3}", "not a QGC plan"),
    (json.dumps({"mission": {"items": [{"type": "ComplexItem"}]}}), "SimpleItem"),
    (json.dumps({"mission": {"items": [{"type": "SimpleItem", "command": 16, "frame": 3,
                                        "params": [1, 2]}]}}), "7 entries"),
    ("QGC WPL 999\n", "Unsupported"),
])
def test_bad_files_name_the_problem(tmp_path, text, words):
    f = tmp_path / "bad"
    f.write_text(text)
    with pytest.raises(MissionFileError, match=words):
        load_mission(f)
