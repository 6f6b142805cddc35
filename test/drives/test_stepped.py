"""The stepped clock and bus the CANopen tests run on (feeddrive_ros.drives.stepped): job
order and deadlines, catching up after a stall, in-order delivery of real frames, hold and
release of one receiver, and callback errors kept for the test."""

from __future__ import annotations

import can
import pytest

from feeddrive_ros.drives.stepped import SteppedBus, SteppedClock, WallClock


def test_jobs_run_at_their_deadlines_in_order():
    clock = SteppedClock(start=1.0)
    runs = []
    clock.every(0.005, lambda t: runs.append(('sync', round(t, 9), clock.now())),
                first=1.0)
    clock.every(0.02, lambda t: runs.append(('hb', round(t, 9), clock.now())))
    clock.sleep(0.02)
    assert [r[:2] for r in runs] == [('sync', 1.0), ('sync', 1.005), ('sync', 1.01),
                                     ('sync', 1.015), ('sync', 1.02), ('hb', 1.02)]
    assert all(r[2] == pytest.approx(r[1], abs=1e-12) for r in runs)   # now = deadline
    assert clock.ns == 1_020_000_000
    with pytest.raises(ValueError, match='period must be > 0'):
        clock.every(0.0, print)


def test_a_stall_runs_overdue_jobs_late_catching_up_or_skipping():
    clock = SteppedClock(start=0.0)
    every, skipping = [], []
    clock.every(0.01, lambda t: every.append((round(t, 9), clock.now())))
    clock.every(0.01, lambda t: skipping.append(round(t, 9)), catch_up=False)
    clock.stall(0.035)
    assert every == [] and skipping == []                # nothing ran during the stall
    clock.sleep(0.0)
    assert [t for t, _ in every] == [0.01, 0.02, 0.03]  # each deadline, in order, late
    assert all(now == pytest.approx(0.035) for _, now in every)
    assert skipping == [0.01]                            # once, then the next one ahead
    clock.sleep(0.01)
    assert [t for t, _ in every][-1] == 0.04 and skipping == [0.01, 0.04]


def test_a_job_must_not_wait_and_a_cancelled_job_stops():
    clock = SteppedClock()
    job = clock.every(0.001, lambda t: clock.sleep(0.001), name='waiter')
    with pytest.raises(RuntimeError, match="inside job 'waiter'"):
        clock.sleep(0.002)
    job.cancel()
    clock.sleep(0.01)
    assert job.runs == 1 and clock.jobs == []


def test_the_bus_delivers_every_frame_to_the_others_in_order_stamped():
    clock = SteppedClock(start=5.0)
    bus = SteppedBus(clock)
    a, b, c = bus.network(), bus.network(), bus.network()
    got = {n: [] for n in 'abc'}
    for name, net in zip('abc', (a, b, c)):
        net.subscribe(0x100, lambda cid, data, ts, name=name: got[name].append(
            (bytes(data), ts)))
    # b answers each frame from its callback: the answer comes after the frame everywhere
    b.subscribe(0x100, lambda cid, data, ts: data[0] == 1 and b.send_message(0x100, b'\x02'))
    a.send_message(0x100, b'\x01')
    assert got['a'] == [(b'\x02', 5.0)] and got['c'] == [(b'\x01', 5.0), (b'\x02', 5.0)]
    assert got['b'] == [(b'\x01', 5.0)]                  # not its own frame
    bus.hold(c)
    clock.sleep(0.5)
    a.send_message(0x100, b'\x03')
    assert got['c'][-1] == (b'\x02', 5.0)
    clock.sleep(0.5)
    bus.release(c)
    assert got['c'][-1] == (b'\x03', 5.5)               # stamped when sent
    assert bus.frames == 3 and bus.errors == []
    assert a.bus.channel_info.startswith('Stepped bus')


def test_periodic_frames_are_jobs_and_callback_errors_are_kept():
    clock = SteppedClock(start=0.0)
    bus = SteppedBus(clock)
    a, b = bus.network(), bus.network()
    seen = []
    b.subscribe(0x701, lambda cid, data, ts: seen.append((bytes(data), round(ts, 9))))
    task = a.send_periodic(0x701, b'\x05', 0.1)
    clock.sleep(0.25)
    task.update(b'\x7f')
    clock.sleep(0.1)
    task.stop()
    clock.sleep(1.0)
    assert seen == [(b'\x05', 0.0), (b'\x05', 0.1), (b'\x05', 0.2), (b'\x7f', 0.3)]

    def boom(cid, data, ts):
        raise ValueError('bad frame')
    b.subscribe(0x200, boom)
    a.send_message(0x200, b'')
    assert bus.errors == ['0x200: ValueError: bad frame']
    a.disconnect()
    with pytest.raises(RuntimeError):
        a.send_message(0x200, b'')
    b.disconnect()
    other = type(a)(can.Bus(interface='virtual', channel='other'))
    with pytest.raises(ValueError, match='not a network of this stepped bus'):
        bus.hold(other)
    other.disconnect()


def test_the_wall_clock_is_real_time():
    import time
    w = WallClock()
    assert not w.stepped and abs(w.bus_time() - time.time()) < 1.0
    assert abs(w.time_ns() - time.time_ns()) < 10**9 and w.now() <= time.monotonic()
