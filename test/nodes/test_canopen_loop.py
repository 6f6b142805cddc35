"""The closed loop over simulated CiA 402 drives (CANopen frames on the virtual bus, plant,
controller and trajectory as separate processes over DDS, wall-clock 200 Hz) against the
direct simulation, configuration F at 9.5 mm/s."""

from __future__ import annotations

import pytest

from feeddrive_ros.experiment import run_experiment

#: a drive whose torque set-point resolution (0x6071 in per mille of rated torque) is fine
#: enough not to limit the sub-micron contour: the comparison isolates CANopen transport
#: and timing. With the shipped 400 W ball-screw drive (0.8 N per unit) the quantisation
#: dominates (README, "CiA 402 drives").
FINE = ['-p', 'x.drive.newtons_per_permille:=0.01', '-p', 'y.drive.newtons_per_permille:=0.01',
        '-p', 'can.max_force:=300.0']

#: no force noise in either run. The noise is one seeded draw per step from the plant's
#: start, and the wall-clock run's lead before the motion (discovery, enable) is never the
#: same length, so each run would see another realisation: the direct simulation's own
#: maximum over this 4 s path spreads 0.389-0.439 um with the start time alone (measured),
#: wider than the comparison. Without it both runs are deterministic and what is left of a
#: difference is CANopen transport and timing.
QUIET = ['-p', 'sim.force_noise_std:=0.0']


#: a run whose SYNC master was held up this long [ms] at some cycle was disturbed by the
#: machine, not by CANopen: this VM's vCPUs are paused by the host now and then, 16 % of
#: the wall time in gaps of up to 150 ms when it is busy. A good run here shows up to
#: ~160 ms; disturbed runs 340-700 ms (then the table drifts with a held torque, and the
#: safety checks rightly trip: following_error, sync_lost)
DISTURBED_MS = 250.0


def test_canopen_loop_matches_direct_simulation(domain_id, first_undisturbed):
    direct = run_experiment('F', 'paper_circle_high', 1, cycles=0.3, domain_id=domain_id,
                            output_root=None, quiet=True, extra={'plant': QUIET})

    def late(run):                             # a run the machine did not disturb, judged by
        worst = float(run.plant_status['worst_late_ms'])                    # timing only
        return worst >= DISTURBED_MS and f'SYNC master held up {worst} ms'

    canopen = first_undisturbed(
        lambda: run_experiment('F', 'paper_circle_high', 1, cycles=0.3, domain_id=domain_id,
                               output_root=None, quiet=True, backend='cia402',
                               extra={'plant': FINE + QUIET}), late)
    st = canopen.plant_status
    assert st['fault'] == 'none'
    # every SYNC completed (the last one may be in flight when the status was taken)
    assert int(st['cycles_missed']) == 0 and int(st['syncs']) > 1500
    assert int(st['syncs']) - int(st['first_complete_cycle']) - int(st['cycles_complete']) <= 1
    assert abs(canopen.metrics.samples - direct.metrics.samples) <= 1   # grid phase
    a, b = canopen.metrics.as_um(), direct.metrics.as_um()
    # what is left: the 0.01 N torque steps and the few commands that missed their SYNC
    # after a pause (late_commands) move the path by a fraction of an encoder count (25 nm
    # in both runs), enough to flip single readings by one count, 6 % of this 0.41 um
    # maximum (benchmarks/canopen_loop.py --only match; README, "CiA 402 drives")
    for key in ('max_contour_error_um', 'rms_um'):
        assert a[key] == pytest.approx(b[key], rel=0.10), (key, a, b, st)
