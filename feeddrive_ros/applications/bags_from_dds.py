"""Record the sample bags of ``bags/`` from this package's own simulation.

    python -m feeddrive_ros.applications.bags_from_dds --output bags

* ``identification_sine``: the identification experiment of Sec. 3.4: eq. (6) on both
  axes (``paper_sine``, three repetitions), PD control eq. (4) with 1600 s^-2 / 80 s^-1
  and the disturbance observer eq. (5), no friction feed-forward.
* ``constant_velocity_sweep``: the 23 constant-velocity runs of Sec. 3.3
  (``paper_sweep``, each speed forward and backward), same controller.

Each is a run of plant, controller and trajectory over DDS in lockstep, recorded by the
``recorder`` node (MCAP, zstd chunks, sim-time stamps, seed 1) with the topics
``joint_states``, ``joint_commands``, ``reference`` and ``/diagnostics``. An existing
bag is not replaced unless ``--overwrite`` is given.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from .experiment import run_experiment

#: Sec. 3.4 / 3.3 controller: eq. (4) per axis with the observer of eq. (5)
IDENTIFICATION_CONTROLLER = ['-p', 'law:=pd', '-p', 'k_v:=[80.0, 80.0]', '-p',
                             'k_p:=[1600.0, 1600.0]', '-p', 'friction_compensation:=none',
                             '-p', 'disturbance_observer:=true']
#: what the identifier reads (joint_states, reference) plus commands and diagnostics
TOPICS = ['-p', "topics:=['joint_states', 'joint_commands', 'reference', '/diagnostics']"]
BAGS = {
    'identification_sine': 'paper_sine',
    'constant_velocity_sweep': 'paper_sweep',
}


def make(output: Path, names=tuple(BAGS), overwrite: bool = False, seed: int = 1) -> list[Path]:
    """Record the named sample bags into ``output``; returns their paths."""
    output.mkdir(parents=True, exist_ok=True)
    made = []
    for name in names:
        path = output / name
        if path.exists():
            if not overwrite:
                raise FileExistsError(f'{path}: exists; pass --overwrite to record it again')
            shutil.rmtree(path)
        print(f'sample bag {path}: preset {BAGS[name]}', flush=True)
        run_experiment('', BAGS[name], seed=seed, output_root=None, record=str(path),
                       record_args=tuple(TOPICS),
                       extra={'controller': IDENTIFICATION_CONTROLLER})
        made.append(path)
    return made


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--output', default='bags')
    ap.add_argument('--only', choices=sorted(BAGS), action='append')
    ap.add_argument('--overwrite', action='store_true')
    a = ap.parse_args(argv)
    try:
        make(Path(a.output), tuple(a.only or BAGS), a.overwrite)
    except (FileExistsError, RuntimeError, TimeoutError) as exc:
        print(f'bags_from_dds: {exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
