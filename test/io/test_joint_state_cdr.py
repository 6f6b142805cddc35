"""JointStateCodec against rclpy's own serialization and against rosbags."""

import math

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

from feeddrive_ros.io.joint_state_cdr import JointStateCodec


def msg(stamp_ns, names, position=(), velocity=(), effort=(), frame_id=''):
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    m.header.frame_id = frame_id
    m.name = list(names)
    m.position, m.velocity, m.effort = (list(map(float, x)) for x in (position, velocity, effort))
    return m


@pytest.mark.parametrize('names, fields', [
    (['x', 'y'], ('position', 'velocity', 'effort')),
    (['x', 'y'], ('effort',)),
    (['x', 'y'], ('position', 'effort')),
    (['axis_long_name', 'y', 'z'], ('position', 'velocity', 'effort')),
    (['x'], ('velocity',)),
])
def test_encode_is_what_rclpy_decodes_and_decode_reads_what_rclpy_writes(names, fields):
    codec = JointStateCodec(names, fields)
    n = len(names)
    vals = {f: [0.1 * (i + 1) + 10 * k for i in range(n)] for k, f in enumerate(fields)}
    for stamp in (0, 5_000_000, 1_797_087_136_512_201_319):
        raw = codec.encode(stamp, **vals)
        back = deserialize_message(raw, JointState)
        assert back.header.stamp.sec * 1_000_000_000 + back.header.stamp.nanosec == stamp
        assert back.header.frame_id == '' and list(back.name) == names
        for f in ('position', 'velocity', 'effort'):
            assert list(getattr(back, f)) == vals.get(f, [])
        # rclpy's bytes (with its uninitialised padding and trailing bytes) decode too
        ours = codec.decode(serialize_message(msg(stamp, names, **vals)))
        assert ours == (stamp, {f: tuple(vals[f]) for f in fields})
        assert codec.decode(raw) == ours


def test_encode_reads_back_with_rosbags():
    store = get_typestore(Stores.ROS2_JAZZY)
    codec = JointStateCodec(['x', 'y'])
    raw = codec.encode(12_000_000_345, position=(1.5, -2.0), velocity=(0.0, math.inf),
                       effort=(3.0, 4.0))
    m = store.deserialize_cdr(raw, 'sensor_msgs/msg/JointState')
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (12, 345)
    assert list(m.name) == ['x', 'y'] and list(m.velocity) == [0.0, math.inf]


@pytest.mark.parametrize('other', [
    msg(0, ['y', 'x'], (1, 2), (3, 4), (5, 6)),              # the same names, other order
    msg(0, ['x', 'z'], (1, 2), (3, 4), (5, 6)),              # other names
    msg(0, ['x', 'y'], (1, 2), (3, 4), (5, 6), frame_id='table'),
    msg(0, ['x', 'y'], (1, 2), (), (5, 6)),                  # a field missing
    msg(0, ['x', 'y'], (1, 2, 3), (3, 4), (5, 6)),           # a field too long
    msg(0, ['x'], (1,), (3,), (5,)),
])
def test_other_layouts_are_not_decoded_here(other):
    codec = JointStateCodec(['x', 'y'])
    assert codec.decode(serialize_message(other)) is None


def test_truncated_and_big_endian_are_refused():
    codec = JointStateCodec(['x', 'y'])
    raw = codec.encode(1, (1, 2), (3, 4), (5, 6))
    assert codec.decode(raw[:-1]) is None
    assert codec.decode(b'\x00\x00' + raw[2:]) is None       # CDR big endian
    with pytest.raises(ValueError, match="unknown JointState field 'torque'"):
        JointStateCodec(['x'], ('torque',))


def test_nan_is_decoded_for_the_caller_to_refuse():
    codec = JointStateCodec(['x', 'y'])
    _, values = codec.decode(serialize_message(msg(0, ['x', 'y'], (math.nan, 0), (0, 0), (0, 0))))
    assert math.isnan(values['position'][0])


def test_decode_finite_leaves_a_non_finite_value_to_the_general_path():
    codec = JointStateCodec(['x', 'y'])
    good = serialize_message(msg(5, ['x', 'y'], (1.0, 2.0), (0, 0), (0, 0)))
    assert codec.decode_finite(good) == codec.decode(good)
    for bad in (math.nan, math.inf, -math.inf):
        raw = serialize_message(msg(5, ['x', 'y'], (1.0, 2.0), (0, bad), (0, 0)))
        assert codec.decode(raw) is not None and codec.decode_finite(raw) is None
    other = serialize_message(msg(5, ['y', 'x'], (1.0, 2.0), (0, 0), (0, 0)))
    assert codec.decode_finite(other) is None


@pytest.mark.parametrize('stamp', [0, 5_000_000, 1_797_087_136_512_201_319])
def test_clock_and_vector3_stamped_encoders_are_what_rclpy_decodes(stamp):
    from geometry_msgs.msg import Vector3Stamped
    from rosgraph_msgs.msg import Clock

    from feeddrive_ros.io.joint_state_cdr import encode_clock, encode_vector3_stamped
    sec, nsec = divmod(stamp, 1_000_000_000)
    c = deserialize_message(encode_clock(stamp), Clock)
    assert (c.clock.sec, c.clock.nanosec) == (sec, nsec)
    ref = Clock()
    ref.clock.sec, ref.clock.nanosec = sec, nsec
    assert encode_clock(stamp) == serialize_message(ref)     # no padding: byte for byte
    raw = encode_vector3_stamped(stamp, 1.5, -2.0e-6, 3.25e-9)
    v = deserialize_message(raw, Vector3Stamped)
    assert (v.header.stamp.sec, v.header.stamp.nanosec, v.header.frame_id) == (sec, nsec, '')
    assert (v.vector.x, v.vector.y, v.vector.z) == (1.5, -2.0e-6, 3.25e-9)
    assert len(raw) == len(serialize_message(v))


def test_decode_vector3_stamped_reads_rclpy_and_refuses_other_layouts():
    from geometry_msgs.msg import Vector3Stamped

    from feeddrive_ros.io.joint_state_cdr import decode_vector3_stamped, encode_vector3_stamped
    v = Vector3Stamped()
    v.header.stamp.sec, v.header.stamp.nanosec = 7, 5_000_000
    v.vector.x, v.vector.y, v.vector.z = 1.0, -2.5, 3e-9
    assert decode_vector3_stamped(serialize_message(v)) == (7_005_000_000, 1.0, -2.5, 3e-9)
    assert decode_vector3_stamped(encode_vector3_stamped(9, 0.5, 0.25, 0.125)) == \
        (9, 0.5, 0.25, 0.125)
    v.header.frame_id = 'map'                       # another layout: the general way
    assert decode_vector3_stamped(serialize_message(v)) is None
    assert decode_vector3_stamped(b'') is None
