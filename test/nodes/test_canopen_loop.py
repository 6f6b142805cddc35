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


#: a run whose SYNC master was held up this long [ms] at some cycle was disturbed by the
#: machine, not by CANopen: this VM's vCPUs are paused by the host now and then, 16 % of
#: the wall time in gaps of up to 150 ms when it is busy. A good run here shows up to
#: ~160 ms; disturbed runs 340-700 ms (then the table drifts with a held torque, and the
#: safety checks rightly trip: following_error, sync_lost)
DISTURBED_MS = 250.0


def test_canopen_loop_matches_direct_simulation(domain_id):
    direct = run_experiment('F', 'paper_circle_high', 1, cycles=0.3, domain_id=domain_id,
                            output_root=None, quiet=True)
    worst = []
    for _ in range(3):                     # a run the machine did not disturb, judged by
        canopen = run_experiment('F', 'paper_circle_high', 1, cycles=0.3,   # timing only
                                 domain_id=domain_id, output_root=None, quiet=True,
                                 backend='cia402', extra={'plant': FINE})
        st = canopen.plant_status
        worst.append(float(st['worst_late_ms']))
        if worst[-1] < DISTURBED_MS:
            break
    else:
        pytest.skip(f'the machine held the SYNC master up by {worst} ms in 3 runs '
                    f'(>= {DISTURBED_MS} ms): no undisturbed run to compare')
    assert st['fault'] == 'none'
    # every SYNC completed (the last one may be in flight when the status was taken)
    assert int(st['cycles_missed']) == 0 and int(st['syncs']) > 1500
    assert int(st['syncs']) - int(st['first_complete_cycle']) - int(st['cycles_complete']) <= 1
    assert abs(canopen.metrics.samples - direct.metrics.samples) <= 1   # grid phase
    a, b = canopen.metrics.as_um(), direct.metrics.as_um()
    for key in ('max_contour_error_um', 'rms_um'):
        assert a[key] == pytest.approx(b[key], rel=0.10), (key, a, b, st)
