"""Batch decoding of raw CDR ``sensor_msgs/msg/JointState`` messages into numpy arrays.

Raw messages (as stored in rosbag2 bags: 4-byte encapsulation header, then the CDR
payload) are grouped by byte length. Within a group, messages whose *layout bytes*
(encapsulation kind, string and sequence lengths, joint name characters) equal those
of a reference message have their stamp and doubles at the same offsets, so the group
is decoded with a few ``np.frombuffer`` views instead of one Python call per message.
The offsets come from a small CDR walker run on the reference message; CDR aligns
8-byte doubles relative to the payload start, i.e. 4 bytes after the raw start, and
an empty sequence adds no alignment padding (as Fast-CDR 2 and ``rosbags`` do).

Messages the fast path cannot take (big-endian CDR, more than ``_MAX_LAYOUTS``
layouts of one byte length) are decoded one by one with ``rosbags``. A message that
neither path can decode (truncated, garbage) does not raise: it is counted under
``dropped['undecodable']`` so one corrupt record does not cost a whole bag. The
frame_id characters are skipped, not decoded or validated.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache
from typing import Sequence

import numpy as np

TYPENAME = 'sensor_msgs/msg/JointState'
_MAX_LAYOUTS = 64     # layouts tried per byte length before the rest goes the slow way
_FIELDS = ('position', 'velocity', 'effort')


@dataclass(frozen=True)
class JointStateBatch:
    """Decoded JointState messages, one row per used message, rows in input order.

    Attributes
    ----------
    names : tuple of str
        Axis (joint) names; column ``j`` of the value arrays belongs to ``names[j]``.
    stamp : np.ndarray
        Shape (N,), int64: header stamp in ns (``sec * 10**9 + nanosec``).
    position, velocity, effort : np.ndarray
        Shape (N, len(names)), float64, in the message's units (rad or m, rad/s or
        m/s, N*m or N). A message whose field is empty has NaN in that row.
    index : np.ndarray
        Shape (N,), int64: position of each row's message in the input sequence.
    dropped : dict of str to int
        Messages not used, by reason: ``'undecodable'``, ``'names differ'`` (other
        names than ``names``; the same names in another order are reordered, not
        dropped), ``'field length'`` (a field neither empty nor ``len(names)`` long).
    """

    names: tuple[str, ...]
    stamp: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    index: np.ndarray
    dropped: dict[str, int] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.index)


@dataclass
class _Layout:
    key: np.ndarray                         # raw byte indices that fix the layout
    names: tuple[str, ...]
    fields: list[tuple[int, int]]           # (raw offset of first double, count) per field


def _walk(raw) -> _Layout:
    """Walk one little-endian CDR JointState; raise ValueError if it is not one."""
    raw = memoryview(raw).cast('B')
    if len(raw) < 12 or bytes(raw[:2]) != b'\x00\x01':
        raise ValueError('not little-endian CDR')
    key, pos = [0, 1], 8                    # pos: payload offset (raw offset - 4)

    def take(n: int, align: int = 1) -> int:
        nonlocal pos
        pos = -(-pos // align) * align
        if n < 0 or 4 + pos + n > len(raw):
            raise ValueError(f'truncated at payload offset {pos}')
        start, pos = 4 + pos, pos + n
        return start

    def u32() -> int:
        start = take(4, 4)
        key.extend(range(start, start + 4))
        return int.from_bytes(raw[start:start + 4], 'little')

    take(u32())                             # frame_id (characters not part of the key)
    names = []
    for _ in range(u32()):
        n = u32()
        start = take(n)
        if n == 0 or raw[start + n - 1] != 0:
            raise ValueError('joint name not NUL-terminated')
        key.extend(range(start, start + n))
        names.append(bytes(raw[start:start + n - 1]).decode())
    fields = []
    for _ in _FIELDS:
        count = u32()
        fields.append((take(8 * count, 8) if count else 0, count))
    if 4 + pos + 3 < len(raw):              # up to 3 padding bytes allowed, like rosbags
        raise ValueError('trailing bytes')
    return _Layout(np.array(key, np.intp), tuple(names), fields)


def _same_layout(block: np.ndarray, key: np.ndarray) -> np.ndarray:
    """Mask of the rows of ``block`` (n, L) uint8 whose bytes at ``key`` equal row 0's."""
    word = 4 if block.shape[1] % 4 == 0 else 1     # compare 4 bytes at a time if possible
    mask = np.zeros(block.shape[1], np.uint8)
    mask[key] = 0xFF
    words, mask = block.view(f'u{word}'), mask.view(f'u{word}')
    cols = np.flatnonzero(mask)
    sel = words[:, cols] & mask[cols]
    return (sel == sel[0]).all(axis=1)


@cache
def _store():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def _column_map(msg_names, counts, target) -> list[int] | str:
    """Source index of each target column, or the reason the message is dropped."""
    msg_names = tuple(msg_names)
    if msg_names == target:
        perm = list(range(len(target)))
    elif sorted(msg_names) == sorted(target) and len(set(target)) == len(target):
        perm = [msg_names.index(n) for n in target]
    else:
        return 'names differ'
    if any(c not in (0, len(target)) for c in counts):
        return 'field length'
    return perm


def decode_joint_states(raws: Sequence[bytes],
                        names: Sequence[str] | None = None) -> JointStateBatch:
    """Decode raw CDR ``sensor_msgs/msg/JointState`` messages into arrays.

    Parameters
    ----------
    raws : sequence of bytes-like
        N serialized messages, each with its 4-byte CDR encapsulation header.
    names : sequence of str, optional
        Axis names fixing the columns. Default: the names of the first decodable
        message. Messages with the same names in another order are reordered.

    Returns
    -------
    JointStateBatch
        Rows for the usable messages in input order; the others counted in ``dropped``.
    """
    n_in = len(raws)

    def slow(i: int):
        try:
            return _store().deserialize_cdr(raws[i], TYPENAME)
        except Exception:                   # rosbags raises SerdeError and others
            return None

    if names is None:
        names = ()
        for i in range(n_in):
            try:
                names = _walk(raws[i]).names
                break
            except ValueError:
                if (msg := slow(i)) is not None:
                    names = tuple(msg.name)
                    break
    target = tuple(names)
    k = len(target)
    stamp = np.zeros(n_in, np.int64)
    values = {f: np.full((n_in, k), np.nan) for f in _FIELDS}
    ok = np.zeros(n_in, bool)
    dropped: dict[str, int] = {}

    def drop(reason: str, count: int = 1) -> None:
        dropped[reason] = dropped.get(reason, 0) + count

    slow_rows: list[int] = []
    lengths = np.fromiter(map(len, raws), np.int64, n_in)
    order = np.argsort(lengths, kind='stable')
    bounds = np.flatnonzero(np.diff(lengths[order])) + 1
    for idx in np.split(order, bounds) if n_in else []:
        joined = b''.join([raws[i] for i in idx.tolist()])
        block = np.frombuffer(joined, np.uint8).reshape(len(idx), int(lengths[idx[0]]))
        layouts = 0
        while len(idx) and layouts < _MAX_LAYOUTS:
            try:
                lay = _walk(block[0])
            except ValueError:
                slow_rows.append(int(idx[0]))
                block, idx = block[1:], idx[1:]
                continue
            layouts += 1
            same = _same_layout(block, lay.key)
            if same.all():
                sub, out, block, idx = block, idx, block[:0], idx[:0]
            else:
                sub, out, block, idx = block[same], idx[same], block[~same], idx[~same]
            perm = _column_map(lay.names, [c for _, c in lay.fields], target)
            if isinstance(perm, str):
                drop(perm, len(out))
                continue
            sec = np.ascontiguousarray(sub[:, 4:8]).view('<i4')[:, 0]
            nsec = np.ascontiguousarray(sub[:, 8:12]).view('<u4')[:, 0]
            stamp[out] = sec.astype(np.int64) * 1_000_000_000 + nsec
            for f, (start, count) in zip(_FIELDS, lay.fields):
                if count:
                    doubles = np.ascontiguousarray(sub[:, start:start + 8 * count]).view('<f8')
                    values[f][out] = doubles[:, perm]
            ok[out] = True
        slow_rows.extend(idx.tolist())

    for i in slow_rows:
        msg = slow(i)
        if msg is None:
            drop('undecodable')
            continue
        arrays = [np.asarray(getattr(msg, f), np.float64) for f in _FIELDS]
        perm = _column_map(msg.name, [len(a) for a in arrays], target)
        if isinstance(perm, str):
            drop(perm)
            continue
        stamp[i] = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        for f, a in zip(_FIELDS, arrays):
            if len(a):
                values[f][i] = a[perm]
        ok[i] = True

    keep = np.flatnonzero(ok)
    return JointStateBatch(target, stamp[keep], *(values[f][keep] for f in _FIELDS),
                           index=keep.astype(np.int64), dropped=dropped)
