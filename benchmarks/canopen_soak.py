"""Real-bus, real-time soak of the CiA 402 path in private network namespaces.

    .venv/bin/python benchmarks/canopen_soak.py [--only loop,heartbeat,sync]

Needs unprivileged network namespaces (``unshare -rn``): each script of
``benchmarks/netns/`` runs inside one, CAN frames as UDP multicast on its loopback only
(nothing reaches a real network), processes on the wall clock:

``loop`` (netns_loop.py)
    ``drive_sim`` as a process of its own, the master here: enable, a force command,
    torque actual and velocity, a drive fault and its latency, every SYNC answered.
``heartbeat`` (netns_heartbeat.py)
    the ``plant`` node as master in a process, SIGKILL of it: EMCY 0x8130 and quick stop
    within the drives' consumer time (0.3 s); a restarted master leaves the drives off
    until ``~/reset``; an orderly stop is no consumer event.
``sync`` (netns_sync.py)
    the master holds its GIL for a few hundred ms: SYNC from the master's thread or
    python-can's periodic task waits for it, SYNC from a process of its own does not.

The suite covers the logic of each deterministically on a stepped clock and bus
(test/drives/test_canopen.py); this command checks it on real time and real processes,
with the checks the suite once made, and prints the figures. Exit 0 when every check
held, 1 otherwise, 2 when no network namespace can be made here. Results go to
``benchmarks/results/canopen_soak_<time>.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import _results

HERE = Path(__file__).resolve().parent / 'netns'
T = 0.005
N_PER_PERMILLE = 0.79796                      # config/axis_x.yaml, drive.newtons_per_permille


def in_netns(script: str, timeout: float) -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=os.environ.get('ROS_DOMAIN_ID', '150'))
    r = subprocess.run(['unshare', '-rn', 'sh', '-c', 'ip link set lo up && ip route add '
                        f'224.0.0.0/4 dev lo && exec {sys.executable} {HERE / script}'],
                       capture_output=True, text=True, timeout=timeout, env=env,
                       cwd=_results.ROOT)
    if r.returncode != 0:
        raise RuntimeError(f'{script} exited {r.returncode}: {r.stderr[-3000:]}')
    return json.loads(r.stdout.strip().splitlines()[-1])


def check_loop(out: dict) -> list[tuple[str, bool]]:
    effort = round(5 / N_PER_PERMILLE) * N_PER_PERMILLE
    return [
        ('both drives enabled', out['enabled'] == ['OPERATION_ENABLED'] * 2),
        ('torque actual = the quantised command',
         all(abs(a - b) < 1e-9 for a, b in zip(out['effort'], [effort, -effort]))),
        ('velocity follows the force', out['velocity'][0] > 0 > out['velocity'][1]),
        ('drive fault latched within 2 cycles',
         out['fault'] == 'drive_fault' and 0 <= out['fault_latency'] <= 2),
        ('>= 100 samples answered', out['syncs'] >= out['samples_answered'] >= 100),
        ('cycles complete (<= 10 missed)', out['complete'] >= out['syncs'] - out['first'] - 10
         and out['missed'] <= 10),
        ('drive_sim answered every SYNC',
         out['drive_sim'] == f'[drive_sim] answered {out["syncs"]} SYNCs'),
        ('drive_sim exit 0', out['drive_sim_exit'] == 0)]


def check_heartbeat(out: dict) -> list[tuple[str, bool]]:
    checks = [('first master enabled, heartbeats sent',
               bool(out['first_enabled']) and out['master_heartbeats'] >= 3),
              ('SYNC process stopped with the master',
               out['syncs_before_kill'] > 20 and out['syncs_from_0.2_s_after_kill'] == 0),
              ('EMCY 0x8130 heard', bool(out['emcy']))]
    for node, dt in out.get('emcy_after_last_heartbeat', {}).items():
        checks.append((f'drive {node}: EMCY {dt * 1e3:.1f} ms after the last heartbeat '
                       '(0.3-0.55 s)', 0.3 <= dt <= 0.55))
    checks += [
        ('drive_sim logged quick stop on both drives', len(out['drive_sim']) == 2 and all(
            'EMCY 0x8130, 0x6007 = 3: OPERATION_ENABLED -> QUICK_STOP_ACTIVE' in ln
            for ln in out['drive_sim'])),
        ('drives stopped with 0x8130, zero torque', all(
            out['after_kill'][n] == {'state': 'QUICK_STOP_ACTIVE', 'error_code': 0x8130,
                                     'target_torque': 0} for n in ('1', '2'))),
        ('restarted master active, drives answering', bool(out['second_active'])
         and bool(out['second_tpdos'])),
        ('drives off until ~/reset', all('OPERATION_ENABLED' not in s
                                         for s in out['states_before_reset'].values())),
        ('found stopped at configure', 'found at configure in quick stop active'
         in out['fault_logged'][0]),
        ('reset answered, enabled after it', bool(out['service']) and 'drive_fault' in
         out['reset_answer'] and bool(out['enabled_after_reset'])),
        ('orderly stop: no consumer event', out['second_exit'] == 0
         and out['emcy_after_orderly_stop'] == 0),
        ('drive_sim exit 0', out['drive_sim_exit'] == 0)]
    return checks


def check_sync(out: dict) -> list[tuple[str, bool]]:
    checks = []
    for producer, run in out.items():
        checks += [(f'{producer}: a real hold ({run["hold_s"] * 1e3:.0f} ms)',
                    run['hold_s'] >= 0.08),
                   (f'{producer}: no fault, no SYNC after cleanup',
                    run['fault'] is None and run['syncs_after_cleanup'] == 0),
                   (f'{producer}: >= 60 samples', run['samples'] >= 60)]
    for producer in ('thread', 'process'):
        run = out[producer]
        checks.append((f'{producer}: no cycle missed, consecutive',
                       run['missed'] == 0 and bool(run['consecutive'])))
    for producer in ('thread', 'periodic'):
        run = out[producer]
        checks.append((f'{producer}: SYNC waited for the hold (gap '
                       f'{run["max_gap_s"] * 1e3:.0f} ms >= 0.8 x hold)',
                       run['max_gap_s'] >= 0.8 * run['hold_s']))
    run = out['process']
    checks += [(f'process: SYNC went on during the hold (gap {run["max_gap_s"] * 1e3:.0f} '
                'ms < 0.5 x hold)', run['max_gap_s'] < 0.5 * run['hold_s']),
               (f'process: {run["syncs_during_hold"]} SYNCs during the hold (>= half its '
                'periods)', run['syncs_during_hold'] >= 0.5 * run['hold_s'] / T)]
    return checks


RUNS = {'loop': ('netns_loop.py', 120, check_loop),
        'heartbeat': ('netns_heartbeat.py', 150, check_heartbeat),
        'sync': ('netns_sync.py', 120, check_sync)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--only', default='loop,heartbeat,sync')
    a = ap.parse_args(argv)
    if shutil.which('unshare') is None or subprocess.run(
            ['unshare', '-rn', 'true'], capture_output=True).returncode != 0:
        print('canopen_soak: no unprivileged network namespaces here (unshare -rn)',
              file=sys.stderr)
        return 2
    results, failed = {}, 0
    for name in a.only.split(','):
        script, timeout, check = RUNS[name]
        out = in_netns(script, timeout)
        checks = check(out)
        failed += sum(not ok for _, ok in checks)
        results[name] = {'output': out, 'checks': {what: ok for what, ok in checks}}
        print(f'--- {name} ({script})')
        for what, ok in checks:
            print(f'  {"ok  " if ok else "FAIL"} {what}')
    _results.save('canopen_soak', results)
    print(f'{failed} check(s) failed' if failed else 'every check held')
    return 1 if failed else 0


if __name__ == '__main__':
    raise SystemExit(main())
