"""The nodes as separate processes (their console scripts) talking over DDS."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from feeddrive_ros.applications.experiment import node_command, run_experiment

REPO_CONFIG = __import__('pathlib').Path(__file__).resolve().parents[2] / 'config'


STARTUP_CASES = [
    ('controller', ['-p', 'k_v:=[-40.0, 60.0]'], ['k_v', '-40']),
    ('controller', ['-p', 'period:=fast'], ['period']),
    ('controller', ['-p', 'observer.k_ev:=0.0'], ['observer.k_ev']),
    ('controller', ['-p', 'configuration:=Q'], ['configuration', 'Q']),   # H exists (issue 17)
    ('controller', ['-p', 'configuration:=G'], ['x.lugre', 'is missing', 'identifier']),
    ('plant', ['-p', 'mode:=realtime'], ['mode', 'realtime']),
    ('plant', ['-p', 'sim.substeps:=0'], ['sim.substeps']),
    ('trajectory', ['-p', 'preset:=paper_square'], ['preset', 'paper_square']),
    ('trajectory', ['-p', 'radius:=-0.01'], ['radius']),
]
AXIS_EDITS = [
    (('            width: [0.00309, 0.00182, 0.00187]\n', ''),
     'x.friction.gaussian.positive.width'),
    (('height: [0.5174', 'heigth: [0.5174'), 'x.friction.gaussian.positive.heigth'),
    (('model: gaussian', 'model: magic'), 'x.friction.model'),
    (('center: [-0.00216, -0.00591, -0.0139]', 'center: [-0.00216, -0.00591]'),
     'x.friction.gaussian.negative.center'),
]


@pytest.fixture(scope='module')
def refusals(tmp_path_factory):
    """Every start-up that must be refused in this module, run at once (they are
    independent processes that end at start-up): ``(results, files)``, results keyed by
    ``(name, tuple(args))``, files the bad axis files written for them."""
    import os
    env = dict(os.environ)      # conftest: localhost discovery, this run's own domain
    d = tmp_path_factory.mktemp('refusals')
    text = (REPO_CONFIG / 'axis_x.yaml').read_text()
    files = {'invalid': d / 'axis_x.yaml', 'unparsable': d / 'broken.yaml'}
    files['invalid'].write_text(text.replace('width: [0.00309, 0.00182, 0.00187]',
                                             'width: [0.00309, -0.00182, 0.00187]'))
    files['unparsable'].write_text(text.replace('mass: 57.65', 'mass: [57'))
    for i, (edit, _) in enumerate(AXIS_EDITS):
        assert edit[0] in text
        files[i] = d / f'edit{i}' / 'my_axis_x.yaml'
        files[i].parent.mkdir()
        files[i].write_text(text.replace(edit[0], edit[1]))
    runs = [(name, args) for name, args, _ in STARTUP_CASES]
    runs += [('controller', ['--params-file', str(files[k])]) for k in ('invalid', 'unparsable')]
    runs += [(name, ['--params-file', str(files[i])]) for i in range(len(AXIS_EDITS))
             for name in ('controller', 'plant')]
    procs = {(name, tuple(args)): subprocess.Popen(
        node_command(name) + ['--ros-args', *args], env=env, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True) for name, args in runs}
    results = {}
    for key, p in procs.items():
        out, err = p.communicate(timeout=120)
        results[key] = subprocess.CompletedProcess(key, p.returncode, out, err)
    return results, files


def test_console_scripts_are_installed():
    for name in ('trajectory', 'controller', 'plant', 'recorder', 'player', 'identifier'):
        cmd = node_command(name)
        assert len(cmd) == 1, f'console script {name} is not installed next to {sys.executable}'


@pytest.mark.parametrize('name, args, words', STARTUP_CASES)
def test_invalid_startup_configuration_exits_nonzero(refusals, name, args, words):
    r = refusals[0][name, tuple(args)]
    assert r.returncode != 0
    text = r.stdout + r.stderr
    for w in words:
        assert w in text, text


def test_invalid_axis_file_exits_nonzero_naming_the_key(refusals):
    results, files = refusals
    r = results['controller', ('--params-file', str(files['invalid']))]
    assert r.returncode == 2
    assert 'x.friction.gaussian.positive.width[1]' in r.stderr and '-0.00182' in r.stderr


def test_lockstep_over_dds_is_deterministic(domain_id):
    """Same seed: bit-identical joint_states across two runs of three processes each."""
    runs = [run_experiment('F', 'paper_circle_high', seed=s, domain_id=domain_id,
                           output_root=None, cycles=0.1, quiet=True) for s in (7, 7, 8)]
    a, b, c = (r.joint_states for r in runs)
    assert a['t'].size == b['t'].size == c['t'].size > 250
    assert a['t'][0] == b['t'][0] == 0.0          # the monitor saw the run from its start
    for k in ('t', 'position', 'velocity', 'effort'):
        assert np.array_equal(a[k], b[k]), k
    assert not np.array_equal(a['position'], c['position'])     # the seed matters
    # the controller's contour_error topic agrees with the metric computed here
    assert runs[0].topic_contour_max_diff < 1e-12
    assert 0 < runs[0].metrics.max_error < 5e-6


def test_main_job_prints_the_four_metrics(node_env, tmp_path):
    r = subprocess.run([sys.executable, '-m', 'feeddrive_ros.experiment', '--configuration', 'B',
                        '--cycles', '0.1', '--output', str(tmp_path)], env=node_env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    for line in ('max contour error', 'max quadrant glitch', 'RMS contour error',
                 'standard deviation'):
        assert line in r.stdout
    (run_dir,) = list(tmp_path.iterdir())
    assert (run_dir / 'metrics.json').is_file() and (run_dir / 'contour_error.png').is_file()


@pytest.mark.parametrize('i, key', [(i, key) for i, (_, key) in enumerate(AXIS_EDITS)])
def test_broken_axis_file_stops_the_node_naming_file_and_key(refusals, i, key):
    results, files = refusals
    bad = files[i]
    for name in ('controller', 'plant'):
        r = results[name, ('--params-file', str(bad))]
        assert r.returncode == 2, r.stdout + r.stderr
        assert str(bad) in r.stderr and key in r.stderr, r.stderr


def test_unparsable_params_file_is_named(refusals):
    results, files = refusals
    bad = files['unparsable']
    r = results['controller', ('--params-file', str(bad))]
    assert r.returncode == 2 and str(bad) in r.stderr and 'YAML' in r.stderr, r.stderr
