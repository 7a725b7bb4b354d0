"""ros2msg schema text and type hashes built from the installed interface files."""

import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from aslam_tools.core import schemas


def sections(text):
    """Split a rosbag2 full-text definition into {type: text}, the root under ''."""
    parts = text.split('\n' + schemas.SEPARATOR)
    out = {'': parts[0]}
    for part in parts[1:]:
        header, _, body = part.partition('\n')
        assert header.startswith('MSG: ')
        out[header[5:]] = body
    return out


def test_laser_scan_definition_matches_rosbag2_layout():
    d = schemas.message_definition('sensor_msgs/msg/LaserScan')
    assert d.encoding == 'ros2msg' and d.type_name == 'sensor_msgs/msg/LaserScan'
    share = schemas.share_directory('sensor_msgs')
    assert d.text.startswith((share / 'msg' / 'LaserScan.msg').read_text())
    assert list(sections(d.text)) == ['', 'std_msgs/Header', 'builtin_interfaces/Time']


def test_hash_agrees_with_an_independent_implementation():
    ts = get_typestore(Stores.ROS2_JAZZY)
    for name in ('sensor_msgs/msg/LaserScan', 'nav_msgs/msg/OccupancyGrid',
                 'visualization_msgs/msg/MarkerArray'):
        assert schemas.message_definition(name).type_hash == ts.hash_rihs01(name)


def test_every_dependency_once_in_sorted_depth_first_order():
    d = schemas.message_definition('visualization_msgs/msg/MarkerArray')
    names = list(sections(d.text))[1:]
    assert len(names) == len(set(names))
    assert names[0] == 'visualization_msgs/Marker'
    assert 'geometry_msgs/Pose' in names and 'std_msgs/ColorRGBA' in names


def test_custom_type_relative_names_resolve_within_the_package():
    d = schemas.message_definition('aslam_msgs/FrontierArray')
    parts = sections(d.text)
    assert 'aslam_msgs/Frontier' in parts and d.type_hash.startswith('RIHS01_')
    # An independent parser builds the same type graph from the text.
    types = {}
    for name, body in parts.items():
        full = 'aslam_msgs/msg/FrontierArray' if not name else schemas.full_type_name(name)
        types.update(get_types_from_msg(body, full))
    ts = get_typestore(Stores.EMPTY)
    ts.register(types)
    fields = dict(ts.fielddefs['aslam_msgs/msg/FrontierArray'][1])
    assert set(fields) >= {'header', 'frontiers', 'goal', 'compute_time_s'}


def test_msg_dependencies_ignore_comments_constants_and_bounds():
    text = ('# geometry_msgs/Pose not a field\nuint8 A=1\nstring<=5 s\nFoo[] foos\n'
            'geometry_msgs/Point[<=3] pts  # comment\nint32[4] fixed\n')
    assert schemas.msg_dependencies(text, 'pkg') == ['geometry_msgs/Point', 'pkg/Foo']


def test_unknown_types_have_no_definition():
    d = schemas.message_definition('no_such_pkg/msg/Nothing')
    assert (d.encoding, d.text, d.type_hash) == ('', '', '')


@pytest.mark.parametrize('bad', ['LaserScan', 'a/b/c/d', '/x/y', ''])
def test_bad_type_names(bad):
    with pytest.raises(ValueError):
        schemas.split_type_name(bad)
