"""rosbag2 bags with rosbags: writing, reading back with rosbags and with mcap, bad bags."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml
from rosbags.typesys import Stores, get_typestore

from feeddrive_ros.io.bags import BagError, BagWriter, bag_topics, qos_profile, read_messages

STORE = get_typestore(Stores.ROS2_JAZZY)
JointState = STORE.types['sensor_msgs/msg/JointState']
Header = STORE.types['std_msgs/msg/Header']
Time = STORE.types['builtin_interfaces/msg/Time']
REPO = Path(__file__).resolve().parents[2]


def joint_state(k: int) -> bytes:
    import numpy as np
    msg = JointState(header=Header(stamp=Time(sec=k // 200, nanosec=(k % 200) * 5_000_000),
                                   frame_id=''),
                     name=['x', 'y'], position=np.array([k * 1e-6, -k * 1e-6]),
                     velocity=np.array([1e-3, -1e-3]), effort=np.array([0.5, -0.25]))
    return bytes(STORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))


def write_bag(path, n=2000, storage='mcap', compress=True):
    w = BagWriter(path, storage, compress)
    c = w.add_topic('/joint_states', 'sensor_msgs/msg/JointState', [qos_profile(True, False, 100)])
    r = w.add_topic('/latched', 'std_msgs/msg/String', [qos_profile(True, True, 1)])
    for k in range(n):
        w.write(c, 1_000_000_000 + k * 5_000_000, joint_state(k))
    w.write(r, 1_000_000_000, bytes(STORE.serialize_cdr(STORE.types['std_msgs/msg/String'](
        data='hello'), 'std_msgs/msg/String')))
    w.close()
    return w


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_round_trip_bytes_types_qos(tmp_path, storage):
    bag = tmp_path / 'b'
    write_bag(bag, 500, storage)
    msgs = list(read_messages(bag))
    js = [m for m in msgs if m[0] == '/joint_states']
    assert len(js) == 500 and [m[3] for m in js] == [joint_state(k) for k in range(500)]
    assert [m[2] for m in js] == [1_000_000_000 + k * 5_000_000 for k in range(500)]
    topics = {t.name: t for t in bag_topics(bag)}
    assert topics['/joint_states'].msgtype == 'sensor_msgs/msg/JointState'
    assert topics['/joint_states'].count == 500
    assert topics['/latched'].qos[0]['durability'] == 'transient_local'
    assert topics['/joint_states'].qos[0]['reliability'] == 'reliable'


def test_metadata_has_what_ros2_bag_info_needs(tmp_path):
    bag = tmp_path / 'b'
    write_bag(bag, 300)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['message_count'] == 301
    assert info['relative_file_paths'] == ['b.mcap'] and (bag / 'b.mcap').is_file()
    assert info['duration']['nanoseconds'] == 299 * 5_000_000
    assert info['starting_time']['nanoseconds_since_epoch'] == 1_000_000_000
    for t in info['topics_with_message_count']:
        md = t['topic_metadata']
        assert md['serialization_format'] == 'cdr'
        assert md['type_description_hash'].startswith('RIHS01_')
        assert isinstance(md['offered_qos_profiles'], list)
    assert info['custom_data']['recorded_by'] == 'feeddrive_ros'


def test_mcap_library_decodes_every_message(tmp_path):
    """Independently of rosbags: the mcap reader with the mcap-ros2 decoder."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    bag = tmp_path / 'b'
    write_bag(bag, 3000)                      # several 1 MiB chunks, zstd
    n = 0
    with open(bag / 'b.mcap', 'rb') as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            if channel.topic == '/joint_states':
                assert list(decoded.name) == ['x', 'y']
                assert decoded.position[0] == pytest.approx(n * 1e-6)
                n += 1
            else:
                assert decoded.data == 'hello'
    assert n == 3000


def test_existing_directory_is_not_written_into(tmp_path):
    bag = tmp_path / 'b'
    write_bag(bag, 10)
    before = (bag / 'b.mcap').read_bytes()
    with pytest.raises(BagError, match='exists; refusing'):
        BagWriter(bag)
    assert (bag / 'b.mcap').read_bytes() == before
    other = tmp_path / 'notabag'
    other.mkdir()
    (other / 'keep.txt').write_text('x')
    with pytest.raises(BagError, match='not a bag'):
        BagWriter(other, overwrite=True)
    assert (other / 'keep.txt').exists()
    BagWriter(bag, overwrite=True).close()                   # a bag may be replaced


def test_bad_bags_are_named(tmp_path):
    with pytest.raises(BagError, match='no such bag'):
        list(read_messages(tmp_path / 'missing'))
    empty = tmp_path / 'empty'
    empty.mkdir()
    with pytest.raises(BagError, match='no metadata.yaml'):
        list(read_messages(empty))
    bag = tmp_path / 'b'
    write_bag(bag, 50)
    with pytest.raises(BagError, match="topic '/nope' is not in the bag"):
        list(read_messages(bag, ['/nope']))
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: {version: 9}\n')
    with pytest.raises(BagError, match='metadata.yaml: malformed'):
        list(read_messages(bag))


# zstd chunks carry no checksum here (rosbags writes CRC 0), so flipped bytes inside a
# compressed payload can go unnoticed; a broken structure cannot
@pytest.mark.parametrize('where', ['magic', 'garbage', 'truncated_start'])
def test_corrupt_mcap_is_reported(tmp_path, where):
    bag = tmp_path / 'b'
    write_bag(bag, 3000, compress=True)
    data = bytearray((bag / 'b.mcap').read_bytes())
    if where == 'magic':
        data[0:8] = b'NOTMCAP!'
    elif where == 'garbage':
        data = bytearray(os.urandom(len(data)))
    else:
        data = data[:20]                                     # cut inside the header
    (bag / 'b.mcap').write_bytes(bytes(data))
    with pytest.raises(BagError, match=str(bag)):
        list(read_messages(bag))


def test_unknown_type_is_named(tmp_path):
    w = BagWriter(tmp_path / 'b')
    with pytest.raises(BagError, match="unknown message type 'my_pkg/msg/Nothing'"):
        w.add_topic('/t', 'my_pkg/msg/Nothing')
    w.close()


def test_writer_killed_hard_loses_at_most_the_last_chunk(tmp_path):
    bag = tmp_path / 'killed'
    script = textwrap.dedent(f'''
        import os, sys
        sys.path.insert(0, {str(REPO)!r})
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_bags import joint_state
        from feeddrive_ros.io.bags import BagWriter, qos_profile
        w = BagWriter({str(bag)!r}, compress=False)
        c = w.add_topic('/joint_states', 'sensor_msgs/msg/JointState', [qos_profile(True, False)])
        for k in range(20000):
            w.write(c, k * 5_000_000, joint_state(k))
        os.kill(os.getpid(), 9)
    ''')
    r = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True)
    assert r.returncode == -9, r.stderr
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['custom_data']['feeddrive_ros.provisional'] == 'true'
    msgs = list(read_messages(bag))
    # ~150 B per message, 1 MiB chunks: all but the unfinished chunk (< 7000 messages)
    assert 20000 - 7000 < len(msgs) < 20000
    assert [m[3] for m in msgs] == [joint_state(k) for k in range(len(msgs))]
    assert len(msgs) >= meta['message_count']                # what the metadata promised


SAMPLES = REPO / 'bags'


@pytest.mark.parametrize('name, preset', [('identification_sine', 'paper_sine'),
                                          ('constant_velocity_sweep', 'paper_sweep')])
def test_sample_bags_decode_with_rosbags_and_with_mcap(name, preset):
    """Every message of the shipped bags decodes with rosbags and, independently, with
    mcap + mcap-ros2-support; the reference is the preset the README names."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    from feeddrive_ros.core.trajectory import PRESETS, generate
    preset_points = len(generate(PRESETS[preset]))
    bag = SAMPLES / name
    counts = {t.name: t.count for t in bag_topics(bag)}
    assert set(counts) == {'/joint_states', '/joint_commands', '/reference', '/diagnostics'}
    assert counts['/reference'] == 1 and counts['/joint_states'] > 15_000
    n_rosbags = 0
    with AnyReader([bag], default_typestore=STORE) as reader:
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            n_rosbags += 1
            if conn.topic == '/reference':
                assert len(msg.points) == preset_points
                assert list(msg.joint_names) == ['x', 'y']
    n_mcap = 0
    with open(bag / f'{name}.mcap', 'rb') as fh:
        for _, channel, _, decoded in make_reader(
                fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            n_mcap += 1
            if channel.topic == '/joint_states':
                assert len(decoded.position) == 2 and len(decoded.effort) == 2
    assert n_rosbags == n_mcap == sum(counts.values())


def test_version_8_bag_qos_strings_are_read(tmp_path):
    """ros2 bag on Humble/Iron writes version 8, with offered_qos_profiles as a string."""
    from rosbags.rosbag2 import Writer

    from feeddrive_ros.io.bags import replay_settings
    bag = tmp_path / 'v8'
    w = Writer(bag, version=8)
    w.open()
    c = w.add_connection('/ref', 'std_msgs/msg/String', typestore=STORE,
                         offered_qos_profiles=[qos_profile(True, True, 1)])
    w.write(c, 5, bytes(STORE.serialize_cdr(STORE.types['std_msgs/msg/String'](data='a'),
                                            'std_msgs/msg/String')))
    w.close()
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert isinstance(meta['topics_with_message_count'][0]['topic_metadata']
                      ['offered_qos_profiles'], str)
    (topic,) = bag_topics(bag)
    assert replay_settings(topic.qos) == (True, True)
    assert [m[0] for m in read_messages(bag)] == ['/ref']


def test_replay_settings_need_every_publisher():
    from feeddrive_ros.io.bags import replay_settings
    rel = {'reliability': 'reliable', 'durability': 'transient_local'}
    be = {'reliability': 'best_effort', 'durability': 'volatile'}
    assert replay_settings([rel]) == (True, True)
    assert replay_settings([rel, be]) == (False, False)
    assert replay_settings([{'reliability': 1, 'durability': 1}]) == (True, True)   # integers


def test_truncated_bag_not_left_by_the_recorder_is_an_error(tmp_path):
    bag = tmp_path / 'b'
    write_bag(bag, 3000, compress=False)
    data = (bag / 'b.mcap').read_bytes()
    (bag / 'b.mcap').write_bytes(data[:len(data) // 2])         # no footer, not provisional
    with pytest.raises(BagError, match=f'{bag}: cannot be read'):
        list(read_messages(bag))


@pytest.mark.parametrize('content, words', [
    (bytes(range(256)) * 4, ['not UTF-8 text']),                  # random bytes
    (b'- a\n- b\n', ['a list, not a mapping']),
    (b'42\n', ['a int, not a mapping']),
    (b'', ['a NoneType, not a mapping']),
    (b'rosbag2_bagfile_information: [1, 2]\n', ['not a mapping']),
    (b'other_tool: {}\n', ['rosbag2_bagfile_information is missing']),
    (b'{unclosed: [\n', ['malformed']),
])
def test_undecodable_or_non_mapping_metadata_is_named(tmp_path, content, words):
    from feeddrive_ros.io.bags import bag_time_range
    bag = tmp_path / 'b'
    write_bag(bag, 10)
    (bag / 'metadata.yaml').write_bytes(content)
    for call in (bag_topics, bag_time_range, lambda p: list(read_messages(p))):
        with pytest.raises(BagError) as err:
            call(bag)
        text = str(err.value)
        assert str(bag / 'metadata.yaml') in text and 'malformed' in text, text
        for w in words:
            assert w in text, text
