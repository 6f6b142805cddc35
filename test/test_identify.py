"""The identifier's pipeline on real rosbag2 bags recorded from the simulated plant.

The plant's friction truths here differ from Table 1 and were not tuned to: one has two
Gaussians on one branch and one on the other, one is drawn at random (seeded), one is
Table 1 reshaped. Accuracy is the issue's measure: RMS error of the fitted curve against
the truth over the speeds the bag excites with |v| >= 0.5 mm/s, relative to the truth's
peak there, per axis and direction. The target is 2 %; these tests hold 1 %.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from feeddrive_ros import identify, simbag
from feeddrive_ros.core.axis import AxisParams
from feeddrive_ros.core.friction import (AxisFriction, ConventionalParams, FrictionMap,
                                         GaussianBranch, GaussianParams)
from feeddrive_ros.core.trajectory import PRESETS, spec_with
from feeddrive_ros.io.axis_yaml import load_axis_file

MASS = {'x': 57.65, 'y': 58.93}
CONV = ConventionalParams(coulomb=1.0, static=1.0, viscous=100.0)


def axis(name, pos: GaussianBranch, neg: GaussianBranch, mass=None) -> AxisParams:
    return AxisParams(name, mass or MASS[name],
                      AxisFriction('gaussian', CONV, GaussianParams(pos, neg)))


#: x: two Gaussians on the positive branch, one on the negative; y: three and two
TRUTH_TWO_ON_ONE = [
    axis('x', GaussianBranch(0.6, 90.0, (0.8, 1.2), (0.002, 0.007), (0.0015, 0.002)),
         GaussianBranch(-0.9, 110.0, (-1.5,), (-0.004,), (0.003,))),
    axis('y', GaussianBranch(1.1, 60.0, (0.6, 0.9, 0.5), (0.001, 0.0045, 0.008),
                             (0.001, 0.0015, 0.002)),
         GaussianBranch(-1.0, 70.0, (-0.7, -0.4), (-0.0025, -0.006), (0.002, 0.0025))),
]


def random_truth(seed: int) -> list[AxisParams]:
    """Eq. (2) truths drawn at random: 1-3 Gaussians per branch in 1-8.5 mm/s."""
    rng = np.random.default_rng(seed)
    out = []
    for name in ('x', 'y'):
        branches = []
        for s in (1.0, -1.0):
            n = int(rng.integers(1, 4))
            centre = np.sort(rng.uniform(0.001, 0.0085, n))
            branches.append(GaussianBranch(
                s * rng.uniform(0.4, 1.4), rng.uniform(50.0, 150.0),
                tuple(s * rng.uniform(0.2, 1.2, n)), tuple(s * centre),
                tuple(rng.uniform(0.0008, 0.0025, n))))
        out.append(axis(name, *branches))
    return out


def relative_errors(fitted: dict[str, AxisParams], truth, v_min=5e-4) -> dict:
    """{(axis, side): RMS error / peak} of the selected model against the truth."""
    out = {}
    for t in truth:
        f = fitted[t.name]
        fit = f.extra['fit']
        for side in ('positive', 'negative'):
            lo, hi = sorted(abs(x) for x in fit[f'velocity_range_{side}'])
            g = np.linspace(max(lo, v_min), hi, 2000) * (1 if side == 'positive' else -1)
            true = FrictionMap(['gaussian'], [None], [t.friction.gaussian])(g[:, None])[:, 0]
            got = FrictionMap([f.friction.model], [f.friction.conventional],
                              [f.friction.gaussian])(g[:, None])[:, 0]
            out[(t.name, side)] = float(np.sqrt(np.mean((got - true) ** 2))
                                        / np.max(np.abs(true)))
    return out


#: for the tests of files and options, not of fits: one Gaussian per direction, no LuGre
#: bristles (the searches over n = 2..4 and the bristle fit are most of an identification)
FILES_ONLY = identify.Options(n_gaussians=1, lugre=False)


def run(tmp_path, bags, **kw):
    out = tmp_path / 'out'
    results = identify.run([str(b) for b in bags], out, MASS, **kw)
    fitted = {a.name: a for p in sorted(out.glob('axis_*.yaml')) for a in load_axis_file(p)}
    return results, fitted, out


@pytest.fixture(scope='module')
def two_on_one_bags(tmp_path_factory):
    d = tmp_path_factory.mktemp('bags')
    simbag.record(d / 'sine', 'paper_sine', TRUTH_TWO_ON_ONE, storage='mcap')
    simbag.record(d / 'sweep', 'paper_sweep', TRUTH_TWO_ON_ONE, storage='sqlite3')
    return d


def test_two_gaussians_on_one_branch_from_sine_and_sweep(tmp_path, two_on_one_bags):
    results, fitted, out = run(tmp_path, [two_on_one_bags / 'sine', two_on_one_bags / 'sweep'])
    errors = relative_errors(fitted, TRUTH_TWO_ON_ONE)
    print({k: f'{100 * e:.3f} %' for k, e in errors.items()})
    assert max(errors.values()) < 0.01, errors
    # the number of Gaussians per direction is recovered, and eq. (2) wins on held-out data
    assert [(f.extra['fit']['n_positive'], f.extra['fit']['n_negative'])
            for f in (fitted['x'], fitted['y'])] == [(2, 1), (3, 2)]
    assert all(f.friction.model == 'gaussian' for f in fitted.values())
    fit = fitted['x'].extra['fit']
    assert fit['rms_heldout_gaussian'] < fit['rms_heldout_conventional']
    assert 'plateaus' in fit['conventional_data']          # eq. (1) from the sweep
    assert sorted(p.name for p in out.iterdir()) == ['axis_x.png', 'axis_x.yaml',
                                                     'axis_y.png', 'axis_y.yaml']
    assert (out / 'axis_x.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_sweep_alone_fits_both_models(tmp_path, two_on_one_bags):
    results, fitted, _ = run(tmp_path, [two_on_one_bags / 'sweep'])
    errors = relative_errors(fitted, TRUTH_TWO_ON_ONE)
    print('sweep only', {k: f'{100 * e:.3f} %' for k, e in errors.items()})
    assert max(errors.values()) < 0.01, errors


@pytest.mark.parametrize('seed', [11, 12])
def test_random_truths_from_the_sine_experiment(tmp_path, seed):
    truth = random_truth(seed)
    simbag.record(tmp_path / 'sine', 'paper_sine', truth)
    _, fitted, _ = run(tmp_path, [tmp_path / 'sine'])
    errors = relative_errors(fitted, truth)
    print(seed, {k: f'{100 * e:.3f} %' for k, e in errors.items()})
    assert max(errors.values()) < 0.01, errors


def test_without_reference_positions_are_differentiated(tmp_path):
    truth = [axis('x', GaussianBranch(0.9, 120.0, (0.7,), (0.003,), (0.0018,)),
                  GaussianBranch(-0.7, 95.0, (-0.5, -0.9), (-0.002, -0.0065), (0.0012, 0.002))),
             TRUTH_TWO_ON_ONE[1]]
    simbag.record(tmp_path / 'sine', 'paper_sine', truth, reference='none')
    _, fitted, _ = run(tmp_path, [tmp_path / 'sine'])
    assert fitted['x'].extra['fit']['acceleration_source'] == 'position'
    errors = relative_errors(fitted, truth)
    print('no reference', {k: f'{100 * e:.3f} %' for k, e in errors.items()})
    assert max(errors.values()) < 0.01, errors


def test_conventional_truth_selects_eq1_with_its_stribeck_term(tmp_path):
    """A plant whose friction *is* eq. (1) with a Stribeck term: the sweep identifies
    it, keeps the Stribeck term and writes model: conventional."""
    conv = ConventionalParams(coulomb=1.0, static=1.8, viscous=110.0,
                              stribeck_velocity=0.0015, stribeck_exponent=2.0)
    dummy = GaussianParams(GaussianBranch(1.0, 100.0), GaussianBranch(-1.0, 100.0))
    truth = [AxisParams(n, MASS[n], AxisFriction('conventional', conv, dummy)) for n in MASS]
    log = simbag.simulate('paper_sweep', truth, truth_model='conventional')
    simbag.write_bag(tmp_path / 'sweep', log, list(MASS))
    _, fitted, _ = run(tmp_path, [tmp_path / 'sweep'])
    for f in fitted.values():
        c = f.friction.conventional
        assert f.extra['fit']['stribeck'] is True
        assert f.friction.model == 'conventional' or (
            f.extra['fit']['rms_heldout_gaussian'] <= f.extra['fit']['rms_heldout_conventional'])
        np.testing.assert_allclose([c.coulomb, c.static, c.viscous, c.stribeck_velocity],
                                   [1.0, 1.8, 110.0, 0.0015], rtol=0.05)


# --- bad input: an error that says what is missing; nothing written ---------------------

def _short(tmp_path, name='short', **spec):
    truth = TRUTH_TWO_ON_ONE
    log = simbag.simulate(spec_with(PRESETS['paper_sine'], **spec), truth)
    simbag.write_bag(tmp_path / name, log, ['x', 'y'])
    return tmp_path / name


def test_bag_without_joint_states(tmp_path):
    from feeddrive_ros.io.bags import BagWriter
    w = BagWriter(tmp_path / 'nojs')
    w.add_topic('/reference', 'trajectory_msgs/msg/JointTrajectory')
    w.close()
    with pytest.raises(identify.IdentificationError,
                       match=r'no /joint_states topic .*paper_sine.*paper_sweep'):
        identify.run([str(tmp_path / 'nojs')], tmp_path / 'out', MASS)
    assert not (tmp_path / 'out').exists()


def test_too_few_samples(tmp_path):
    bag = _short(tmp_path, repeat=1, cycles=0.03)
    with pytest.raises(identify.IdentificationError, match=r'too few joint_states samples'):
        identify.run([str(bag)], tmp_path / 'out', MASS)
    assert not (tmp_path / 'out').exists()


def test_axis_that_never_reverses(tmp_path):
    # half a sine period on each axis: x moves only one way, so one branch is empty
    bag = _short(tmp_path, repeat=1, cycles=0.5)
    with pytest.raises(identify.IdentificationError,
                       match=r'axis x: no velocity reversal.*negative direction.*'
                             r'positive branch of eq. \(2\) has no excitation.*paper_sine'):
        identify.run([str(bag)], tmp_path / 'out', MASS)
    assert not (tmp_path / 'out').exists()


def test_axis_that_is_not_excited(tmp_path):
    bag = _short(tmp_path, repeat=1, axes_mask=(True, False))
    with pytest.raises(identify.IdentificationError,
                       match=r'axis y: no moving samples.*not excited.*paper_sine'):
        identify.run([str(bag)], tmp_path / 'out', MASS)
    assert not (tmp_path / 'out').exists()


def test_nan_samples_are_dropped_and_counted(tmp_path, two_on_one_bags):
    from feeddrive_ros.io.bags import BagWriter, read_messages, typestore
    ts = typestore()
    w = BagWriter(tmp_path / 'nan')
    conns = {}
    spoiled = 0
    for i, (topic, msgtype, t, raw) in enumerate(read_messages(two_on_one_bags / 'sine')):
        conns.setdefault(topic, w.add_topic(topic, msgtype))
        if topic == '/joint_states' and i % 97 == 5:
            msg = ts.deserialize_cdr(raw, msgtype)
            msg.position = np.array([np.nan, msg.position[1]])
            raw = ts.serialize_cdr(msg, msgtype)
            spoiled += 1
        w.write(conns[topic], t, raw)
    w.close()
    _, fitted, _ = run(tmp_path, [tmp_path / 'nan'])
    assert fitted['x'].extra['fit']['dropped_nan'] == spoiled > 100
    assert fitted['y'].extra['fit']['dropped_nan'] == 0
    errors = relative_errors(fitted, TRUTH_TWO_ON_ONE)
    assert max(errors.values()) < 0.01, errors


def test_existing_output_is_not_overwritten(tmp_path, two_on_one_bags):
    out = tmp_path / 'out'
    out.mkdir()
    (out / 'axis_y.yaml').write_text('keep me')
    with pytest.raises(FileExistsError, match='axis_y.yaml: exists'):
        identify.run([str(two_on_one_bags / 'sine')], out, MASS, plot=False)
    assert sorted(p.name for p in out.iterdir()) == ['axis_y.yaml']     # nothing else
    assert (out / 'axis_y.yaml').read_text() == 'keep me'
    identify.run([str(two_on_one_bags / 'sine')], out, MASS, FILES_ONLY, plot=False,
                 overwrite=True)
    doc = yaml.safe_load((out / 'axis_y.yaml').read_text())
    assert doc['/**']['ros__parameters']['y']['friction']['model'] in ('gaussian',
                                                                        'conventional')


def test_missing_mass_and_bad_options_are_named(tmp_path, two_on_one_bags):
    from feeddrive_ros.core.errors import ConfigError
    with pytest.raises(ConfigError, match=r"y\.mass.*is not known"):
        identify.run([str(two_on_one_bags / 'sine')], tmp_path / 'out', {'x': 57.65})
    with pytest.raises(ConfigError, match=r'cutoff_hz.*Nyquist.*100 Hz'):
        identify.run([str(two_on_one_bags / 'sine')], tmp_path / 'out', MASS,
                     identify.Options(cutoff_hz=150.0))
    with pytest.raises(ConfigError, match=r"model.*one of auto, conventional, gaussian.*'best'"):
        identify.Options(model='best').validate()
    assert not (tmp_path / 'out').exists()


def test_forced_n_is_written(tmp_path, two_on_one_bags):
    _, fitted, _ = run(tmp_path, [two_on_one_bags / 'sine'],
                       opts=identify.Options(n_gaussians=3, model='gaussian'))
    g = fitted['x'].friction.gaussian
    assert (g.positive.n, g.negative.n) == (3, 3)
    assert fitted['x'].extra['fit']['n_selection'] == 'forced by n_gaussians'
    assert fitted['x'].extra['fit']['rms_heldout_gaussian'] > 0


def test_axes_selects_a_subset(tmp_path, two_on_one_bags):
    out = tmp_path / 'out'
    (res,) = identify.run([str(two_on_one_bags / 'sine')], out, {'y': 58.93}, FILES_ONLY,
                          axes=['y'], plot=False)
    assert res.params.name == 'y' and [p.name for p in out.iterdir()] == ['axis_y.yaml']
    with pytest.raises(identify.IdentificationError, match=r'axis z: not in the joint_states'):
        identify.run([str(two_on_one_bags / 'sine')], tmp_path / 'o2', {'z': 1.0}, axes=['z'])


def test_overwrite_failure_keeps_the_old_files(tmp_path, two_on_one_bags, monkeypatch):
    out = tmp_path / 'out'
    out.mkdir()
    for n in ('x', 'y'):
        (out / f'axis_{n}.yaml').write_text(f'old {n}')
    real = identify.plot_axis

    def fail_for_y(result, path):
        if result.params.name == 'y':
            raise OSError('disk full')
        return real(result, path)
    monkeypatch.setattr(identify, 'plot_axis', fail_for_y)
    with pytest.raises(OSError, match='disk full'):
        identify.run([str(two_on_one_bags / 'sine')], out, MASS, FILES_ONLY, overwrite=True)
    assert sorted(p.name for p in out.iterdir()) == ['axis_x.yaml', 'axis_y.yaml']
    assert [(out / f'axis_{n}.yaml').read_text() for n in 'xy'] == ['old x', 'old y']


def test_even_fold_count_holds_out_both_directions(tmp_path, two_on_one_bags):
    _, fitted, _ = run(tmp_path, [two_on_one_bags / 'sine'], opts=identify.Options(folds=2),
                       plot=False)
    for f in fitted.values():
        fit = f.extra['fit']
        assert fit['selected_by'].startswith('held-out RMS'), fit['selected_by']
        assert min(fit['cv_rms_positive']) > 0 and min(fit['cv_rms_negative']) > 0
    assert [(f.extra['fit']['n_positive'], f.extra['fit']['n_negative'])
            for f in (fitted['x'], fitted['y'])] == [(2, 1), (3, 2)]


def test_same_bag_twice_is_refused(tmp_path, two_on_one_bags):
    from feeddrive_ros.core.errors import ConfigError
    b = str(two_on_one_bags / 'sine')
    with pytest.raises(ConfigError, match='same bag twice'):
        identify.run([b, b + '/'], tmp_path / 'out', MASS)


def test_a_later_reference_replaces_the_rest_of_an_earlier_one():
    """Re-planning, as the controller's ReferenceBuffer treats it: plan B from 5 s on
    replaces plan A's points at and after 5 s, even off A's time grid."""
    from feeddrive_ros.io.bags import typestore
    ts = typestore()
    T = ts.types
    Pt, JT = T['trajectory_msgs/msg/JointTrajectoryPoint'], T['trajectory_msgs/msg/JointTrajectory']
    D, Hd, Tm = (T['builtin_interfaces/msg/Duration'], T['std_msgs/msg/Header'],
                 T['builtin_interfaces/msg/Time'])

    def plan(t0_ns, n, p):
        pts = [Pt(positions=np.array([p]), velocities=np.array([0.0]),
                  accelerations=np.array([0.0]), effort=np.zeros(0),
                  time_from_start=D(sec=(k * 5_000_000) // 10**9,
                                    nanosec=(k * 5_000_000) % 10**9)) for k in range(n)]
        msg = JT(header=Hd(stamp=Tm(sec=t0_ns // 10**9, nanosec=t0_ns % 10**9), frame_id=''),
                 joint_names=['x'], points=pts)
        return ts.serialize_cdr(msg, JT.__msgtype__)
    t, p, _, _ = identify._reference_points([plan(0, 2001, 0.0), plan(5_002_500_000, 1001, 1.0)],
                                            ['x'])
    assert np.all(p[t < 5.0025, 0] == 0.0) and np.all(p[t >= 5.0025, 0] == 1.0)
    assert np.all(np.diff(t) > 0) and t[-1] == pytest.approx(10.0025)
