"""The closed loop over simulated CiA 402 drives (CANopen frames on the virtual bus, plant,
controller and trajectory as separate processes over DDS, wall-clock 200 Hz) against the
direct simulation, configuration F at 9.5 mm/s."""

from __future__ import annotations

import pytest

from feeddrive_ros.applications.experiment import CANOPEN_DISTURBED_MS as DISTURBED_MS
from feeddrive_ros.applications.experiment import CANOPEN_FINE as FINE
from feeddrive_ros.applications.experiment import NO_FORCE_NOISE as QUIET
from feeddrive_ros.applications.experiment import run_experiment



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
        assert a[key] == pytest.approx(b[key], rel=0.10), (
            f'{key}: cia402 {a[key]:.4f} um, direct {b[key]:.4f} um; plant status '
            + ', '.join(f'{k}={v}' for k, v in st.items()))
