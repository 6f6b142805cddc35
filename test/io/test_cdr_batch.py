"""Batch CDR decoding of JointState: bit-exact against rosbags, reordering, drops, order."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal
from rosbags.typesys import Stores, get_typestore

from feeddrive_ros.io import cdr_batch
from feeddrive_ros.io.cdr_batch import TYPENAME, JointStateBatch, decode_joint_states

STORE = get_typestore(Stores.ROS2_JAZZY)
JointState = STORE.types[TYPENAME]
Header = STORE.types['std_msgs/msg/Header']
Time = STORE.types['builtin_interfaces/msg/Time']
RNG = np.random.default_rng(7)


def make(names, k=0, frame='', n_pos=None, n_vel=None, n_eff=None, sec=None,
         little_endian=True) -> bytes:
    """A serialized JointState; field lengths default to len(names), values random."""
    n = len(names)

    def vals(m):
        return RNG.standard_normal(n if m is None else m) * 10.0 ** RNG.integers(-9, 9)
    msg = JointState(
        header=Header(stamp=Time(sec=k if sec is None else sec, nanosec=(k * 7919) % 10**9),
                      frame_id=frame),
        name=list(names), position=vals(n_pos), velocity=vals(n_vel), effort=vals(n_eff))
    return bytes(STORE.serialize_cdr(msg, TYPENAME, little_endian=little_endian))


def expected(raws, rows, names):
    """Rows decoded one by one with rosbags and reordered to ``names`` (NaN if empty)."""
    out = {f: np.full((len(rows), len(names)), np.nan)
           for f in ('position', 'velocity', 'effort')}
    stamp = np.zeros(len(rows), np.int64)
    for r, i in enumerate(rows):
        msg = STORE.deserialize_cdr(raws[i], TYPENAME)
        perm = [msg.name.index(n) for n in names]
        stamp[r] = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        for f, a in out.items():
            if len(getattr(msg, f)):
                a[r] = getattr(msg, f)[perm]
    return stamp, out


def check(batch: JointStateBatch, raws, rows, names):
    assert batch.names == tuple(names)
    assert_array_equal(batch.index, rows)
    assert batch.index.dtype == np.int64 and batch.stamp.dtype == np.int64
    stamp, out = expected(raws, rows, names)
    assert_array_equal(batch.stamp, stamp)
    for f, a in out.items():
        got = getattr(batch, f)
        assert got.shape == (len(rows), len(names)) and got.dtype == np.float64
        assert_array_equal(got, a)


@pytest.mark.parametrize('frame', ['', 'a', 'map', 'base_li'])
@pytest.mark.parametrize('names', [('x',), ('x', 'yy'), ('axis_1', 'b', 'cde')])
def test_alignment_variants_bit_exact(frame, names):
    raws = [make(names, k, frame) for k in range(20)]
    batch = decode_joint_states(raws)
    check(batch, raws, range(20), names)
    assert batch.dropped == {} and len(batch) == 20


@pytest.mark.parametrize('frame', ['', 'a', 'map', 'base_li'])
def test_empty_fields_give_nan(frame):
    names = ('x', 'yy')
    raws = [make(names, 0, frame, n_vel=0, n_eff=0), make(names, 1, frame, n_pos=0),
            make(names, 2, frame, n_eff=0), make(names, 3, frame, 0, 0, 0)]
    batch = decode_joint_states(raws)
    check(batch, raws, range(4), names)
    assert np.isnan(batch.velocity[0]).all() and np.isnan(batch.position[1]).all()
    assert np.isnan(batch.position[3]).all() and not np.isnan(batch.effort[1]).any()


def test_reordered_names_and_given_names():
    raws = [make(('x', 'y', 'z'), 0), make(('z', 'x', 'y'), 1), make(('y', 'z', 'x'), 2)]
    check(decode_joint_states(raws), raws, range(3), ('x', 'y', 'z'))
    batch = decode_joint_states(raws, names=['z', 'y', 'x'])
    check(batch, raws, range(3), ('z', 'y', 'x'))
    assert batch.position[0, 0] == STORE.deserialize_cdr(raws[0], TYPENAME).position[2]


def test_drops_are_counted():
    raws = [make(('x', 'y'), 0), make(('x', 'q'), 1), make(('x',), 2),
            make(('x', 'y'), 3, n_vel=1), make(('x', 'y'), 4, n_pos=3),
            make(('x', 'y'), 5)[:-3], b'', b'\x00\x01\x00\x00garbage!', make(('x', 'y'), 8),
            make(('x', 'x'), 9)]
    batch = decode_joint_states(raws)
    check(batch, raws, [0, 8], ('x', 'y'))
    assert batch.dropped == {'names differ': 3, 'field length': 2, 'undecodable': 3}


def test_trailing_padding_accepted_like_rosbags():
    raws = [make(('x', 'yy'), k, 'map') + b'\x00' * (k % 4) for k in range(12)]
    assert len({len(r) % 4 for r in raws}) == 4
    check(decode_joint_states(raws), raws, range(12), ('x', 'yy'))
    bad = decode_joint_states([make(('x',), 0) + b'\x00' * 4])
    assert len(bad) == 0 and bad.dropped == {'undecodable': 1}


def test_names_from_first_decodable_message():
    raws = [b'\x00\x01\x00\x00\xff', make(('b', 'a'), 1), make(('a', 'b'), 2)]
    batch = decode_joint_states(raws)
    check(batch, raws, [1, 2], ('b', 'a'))
    assert batch.dropped == {'undecodable': 1}


def test_big_endian_goes_through_slow_path():
    raws = [make(('x', 'y'), k, 'map', little_endian=k % 2 == 0) for k in range(6)]
    assert raws[1][:2] == b'\x00\x00'
    check(decode_joint_states(raws), raws, range(6), ('x', 'y'))
    check(decode_joint_states(raws[1:]), raws[1:], range(5), ('x', 'y'))


def test_mixed_lengths_interleaved_keep_input_order():
    frames, axes = ['', 'a', 'map', 'base_li', 'xy'], [('x', 'y'), ('y', 'x')]
    raws = [make(axes[k % 2], k, frames[k % 5], n_eff=0 if k % 3 == 0 else None,
                 sec=-k if k % 4 == 0 else None)
            for k in range(300)]
    assert len({len(r) for r in raws}) > 3
    batch = decode_joint_states(raws)
    check(batch, raws, range(300), ('x', 'y'))
    assert (batch.stamp[4::4] < 0).all()


def test_same_length_different_layouts(monkeypatch):
    raws = [make(('ab', 'c'), 0, ''), make(('a', 'bc'), 1, ''), make(('ab', 'c'), 2, 'q'),
            make(('c', 'ab'), 3, ''), make(('ab', 'c'), 4, 'r')]
    assert len({len(r) for r in raws}) == 1
    batch = decode_joint_states(raws, names=('c', 'ab'))
    check(batch, raws, [0, 2, 3, 4], ('c', 'ab'))
    assert batch.dropped == {'names differ': 1}
    monkeypatch.setattr(cdr_batch, '_MAX_LAYOUTS', 1)     # the rest via rosbags, same result
    capped = decode_joint_states(raws, names=('c', 'ab'))
    check(capped, raws, [0, 2, 3, 4], ('c', 'ab'))
    assert capped.dropped == {'names differ': 1}


def test_fast_path_needs_no_per_message_rosbags(monkeypatch):
    calls = []
    real = type(STORE).deserialize_cdr

    def counting(self, raw, typename):
        calls.append(bytes(raw[:2]))
        return real(self, raw, typename)
    monkeypatch.setattr(type(STORE), 'deserialize_cdr', counting)
    raws = [make(('x', 'y'), k, ['', 'a', 'map'][k % 3], n_vel=k % 2 * 2) for k in range(90)]
    raws += [make(('y', 'x'), 1, little_endian=False), b'\x00\x01']
    batch = decode_joint_states(raws)
    assert sorted(calls) == [b'\x00\x00', b'\x00\x01']
    assert len(batch) == 91 and batch.dropped == {'undecodable': 1}


def test_empty_input_and_memoryview():
    batch = decode_joint_states([])
    assert len(batch) == 0 and batch.names == () and batch.position.shape == (0, 0)
    batch = decode_joint_states([], names=['x'])
    assert batch.velocity.shape == (0, 1)
    raws = [make(('x',), 3, 'map')]
    check(decode_joint_states([memoryview(raws[0])]), raws, [0], ('x',))


def test_200k_messages():
    base = [make(('x', 'y'), k, 'base_link') for k in range(50)]
    raws = [base[k % 50] for k in range(200_000)]
    raws[123_456] = make(('x', 'y'), 1, 'odom')
    batch = decode_joint_states(raws)
    assert len(batch) == 200_000 and batch.dropped == {}
    rows = list(range(0, 200_000, 997)) + [123_456]
    stamp, out = expected(raws, rows, ('x', 'y'))
    assert_array_equal(batch.stamp[rows], stamp)
    for f, a in out.items():
        assert_array_equal(getattr(batch, f)[rows], a)
    assert_array_equal(batch.position[50:100], batch.position[:50])


# --- JointTrajectory -------------------------------------------------------------

from feeddrive_ros.io.cdr_batch import (  # noqa: E402
    TRAJECTORY_TYPENAME,
    TrajectoryPoints,
    decode_joint_trajectories,
)

Trajectory = STORE.types[TRAJECTORY_TYPENAME]
Point = STORE.types['trajectory_msgs/msg/JointTrajectoryPoint']
Duration = STORE.types['builtin_interfaces/msg/Duration']


def point(n, n_acc=None, n_eff=0, t=None):
    """A JointTrajectoryPoint with n positions/velocities, random values and time."""
    def vals(m):
        return RNG.standard_normal(m) * 10.0 ** RNG.integers(-9, 9, m)
    sec, nsec = t if t is not None else (int(RNG.integers(-5, 100)), int(RNG.integers(10**9)))
    return Point(positions=vals(n), velocities=vals(n), accelerations=vals(n if n_acc is None
                                                                         else n_acc),
                 effort=vals(n_eff), time_from_start=Duration(sec=sec, nanosec=nsec))


def traj(names, points, sec=None, frame='', little_endian=True) -> bytes:
    sec = int(RNG.integers(-2**31, 2**31)) if sec is None else sec
    msg = Trajectory(header=Header(stamp=Time(sec=sec, nanosec=int(RNG.integers(10**9))),
                                   frame_id=frame),
                     joint_names=list(names), points=list(points))
    return bytes(STORE.serialize_cdr(msg, TRAJECTORY_TYPENAME, little_endian=little_endian))


def streamed(names, count, frame='', **kw):
    return [traj(names, [point(len(names), **kw)], frame=frame) for _ in range(count)]


def check_traj(got: TrajectoryPoints, raws, names, dropped=None):
    """Compare bit for bit with rosbags, message by message."""
    rows, drops = {f: [] for f in ('msg', 't', 'p', 'v', 'a')}, {}
    for i, raw in enumerate(raws):
        try:
            msg = STORE.deserialize_cdr(raw, TRAJECTORY_TYPENAME)
        except Exception:
            drops['undecodable'] = drops.get('undecodable', 0) + 1
            continue
        if not all(msg.joint_names.count(n) == 1 for n in names):
            drops['names differ'] = drops.get('names differ', 0) + 1
            continue
        perm, m = [msg.joint_names.index(n) for n in names], len(msg.joint_names)
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        for pt in msg.points:
            if not len(pt.positions) == len(pt.velocities) == len(pt.accelerations) == m:
                drops['field length'] = drops.get('field length', 0) + 1
                continue
            rows['msg'].append(i)
            rows['t'].append(stamp + pt.time_from_start.sec * 10**9 + pt.time_from_start.nanosec)
            for key, f in zip('pva', ('positions', 'velocities', 'accelerations')):
                rows[key].append(getattr(pt, f)[perm])
    assert got.names == tuple(names)
    assert got.dropped == drops
    if dropped is not None:
        assert got.dropped == dropped
    assert got.message.dtype == got.time_ns.dtype == np.int64 and got.time.dtype == np.float64
    assert_array_equal(got.message, rows['msg'])
    assert_array_equal(got.time_ns, np.array(rows['t'], np.int64))
    assert_array_equal(got.time, np.array(rows['t'], np.int64) / 1e9)
    for key, f in zip('pva', ('positions', 'velocities', 'accelerations')):
        a = getattr(got, f)
        assert a.dtype == np.float64 and a.shape == (len(rows['msg']), len(names))
        want = np.array(rows[key], np.float64).reshape(len(rows['msg']), len(names))
        assert_array_equal(a.view(np.int64), want.view(np.int64))
    return got


def test_traj_streamed_10k_bit_exact():
    raws = streamed(('x', 'y'), 10_000, 'base_link')
    got = check_traj(decode_joint_trajectories(raws, ('x', 'y')), raws, ('x', 'y'), {})
    assert len(got) == 10_000 and len(np.unique(got.time_ns)) > 9_990


@pytest.mark.parametrize('frame', ['', 'a', 'ab', 'abc', 'abcd', 'abcde', 'abcdef', 'abcdefg'])
@pytest.mark.parametrize('names', [('x',), ('x', 'yy'), ('axis_1', 'b', 'cde')])
def test_traj_alignment_variants(frame, names):
    raws = streamed(names, 10, frame) + streamed(names, 3, frame, n_eff=len(names))
    check_traj(decode_joint_trajectories(raws, names), raws, names, {})
    many = [traj(names, [point(len(names), n_eff=e) for _ in range(n)], frame=frame)
            for n, e in ((40, 0), (17, len(names)), (33, 1), (5, 0))]
    check_traj(decode_joint_trajectories(many, names), many, names, {})


def test_traj_reordered_missing_and_extra_names():
    raws = (streamed(('x', 'y', 'z'), 3) + streamed(('z', 'x', 'y'), 3)
            + streamed(('x', 'q', 'z'), 2) + streamed(('y', 'x'), 2)
            + streamed(('w', 'z', 'v', 'y', 'x'), 3) + streamed(('x', 'y', 'z', 'x'), 1)
            + [traj(('y', 'extra', 'z', 'x'), [point(4) for _ in range(30)])])
    got = check_traj(decode_joint_trajectories(raws, ('x', 'y', 'z')), raws, ('x', 'y', 'z'),
                     {'names differ': 5})
    assert got.positions[3, 0] == STORE.deserialize_cdr(
        raws[3], TRAJECTORY_TYPENAME).points[0].positions[1]
    check_traj(decode_joint_trajectories(raws, ('z', 'x')), raws, ('z', 'x'))
    check_traj(decode_joint_trajectories(raws, ()), raws, ())


@pytest.mark.parametrize('frame', ['', 'abc', 'abcd'])
@pytest.mark.parametrize('n_eff', [0, 1, 2])
def test_traj_multi_point_5000(frame, n_eff):
    raws = [traj(('x', 'y'), [point(2, n_eff=n_eff) for _ in range(5000)], frame=frame)]
    got = check_traj(decode_joint_trajectories(raws, ('y', 'x')), raws, ('y', 'x'), {})
    assert len(got) == 5000 and (got.message == 0).all()


def test_traj_zero_points_and_uniform_bad_lengths():
    raws = [traj(('x',), []), traj((), []), traj(('x',), [point(1, n_acc=0)] * 20),
            traj(('x',), [point(1, n_acc=0)]), traj(('x',), [point(1)] * 2)]
    check_traj(decode_joint_trajectories(raws, ('x',)), raws, ('x',),
               {'names differ': 1, 'field length': 21})


@pytest.mark.parametrize('n', [3, 30])
def test_traj_mixed_point_layouts(n):
    pts = [point(2) for _ in range(n)]
    pts[1] = point(2, n_acc=0)
    pts[-1] = point(2, n_eff=3)
    raws = [traj(('x', 'y'), pts), traj(('x', 'y'), [point(2), point(2, n_acc=3)])]
    check_traj(decode_joint_trajectories(raws, ('x', 'y')), raws, ('x', 'y'),
               {'field length': 2})


def test_traj_undecodable():
    good = streamed(('x', 'y'), 3, 'map')
    big = traj(('x', 'y'), [point(2) for _ in range(50)])
    raws = [good[0], good[1][:-5], b'', b'\x00\x01\x00\x00garbage!', big[:-8], big,
            big + b'\x00' * 8, good[2], good[2] + b'\x00' * 3]
    check_traj(decode_joint_trajectories(raws, ('x', 'y')), raws, ('x', 'y'),
               {'undecodable': 5})


def test_traj_big_endian_and_no_rosbags_on_fast_path(monkeypatch):
    calls = []
    real = type(STORE).deserialize_cdr

    def counting(self, raw, typename):
        calls.append(bytes(raw[:2]))
        return real(self, raw, typename)
    raws = [traj(('x', 'y'), [point(2) for _ in range(k % 3 * 10)], frame='ab'[:k % 3],
                 little_endian=k % 4 != 3) for k in range(12)]
    raws += streamed(('y', 'x'), 5) + [traj(('x', 'y'), [point(2), point(2, n_acc=0)] * 10)]
    assert raws[3][:2] == b'\x00\x00'
    monkeypatch.setattr(type(STORE), 'deserialize_cdr', counting)
    got = decode_joint_trajectories(raws, ('x', 'y'))
    assert calls == [b'\x00\x00'] * 3
    monkeypatch.setattr(type(STORE), 'deserialize_cdr', real)
    check_traj(got, raws, ('x', 'y'), {'field length': 10})


def test_traj_interleaved_keep_input_order():
    raws = []
    for k in range(200):
        n = [1, 1, 0, 3, 25][k % 5]
        raws.append(traj(('x', 'y')[::(-1) ** k], [point(2, n_eff=k % 2) for _ in range(n)],
                         frame='abcdefg'[:k % 7]))
    got = check_traj(decode_joint_trajectories(raws, ('x', 'y')), raws, ('x', 'y'), {})
    assert (np.diff(got.message) >= 0).all()


def test_traj_empty_input_and_memoryview():
    got = decode_joint_trajectories([], ('x', 'y'))
    assert len(got) == 0 and got.positions.shape == (0, 2) and got.dropped == {}
    raws = [traj(('x',), [point(1)]), traj(('x',), [point(1)] * 20)]
    check_traj(decode_joint_trajectories([memoryview(r) for r in raws], ['x']), raws, ['x'])
