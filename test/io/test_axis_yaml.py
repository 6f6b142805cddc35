"""Per-axis parameter files: the shipped values, validation errors, atomic saving."""

from pathlib import Path

import pytest
import yaml
from numpy.testing import assert_allclose

from feeddrive_ros.core.axis import AxisParams
from feeddrive_ros.core.errors import ConfigError
from feeddrive_ros.io.axis_yaml import load_axis_file, save_axis_file

CONFIG = Path(__file__).resolve().parents[2] / 'config'

# Paper numbers as printed (Table 1, Sec. 3.2-3.3): forces in the paper's "N" (= mN),
# velocities in mm/s. NOTES.md 5.1: forces and velocities / 1000, viscous and mass kept.
PAPER = {
    'x': {'mass': 57.65, 'a0': 1255.38, 'a1': 1255.38, 'a2': 105.04,
          'positive': (768.6, 102.48, [517.4, 509.3, 1995.9], [1.76, 5.80, 10.66],
                       [3.09, 1.82, 1.87]),
          'negative': (-768.6, 102.4, [-378.2, -547.5, -4472.0], [-2.16, -5.91, -13.9],
                       [2.26, 1.76, 3.65])},
    'y': {'mass': 58.93, 'a0': 1066.05, 'a1': 1066.05, 'a2': 138.86,
          'positive': (640.5, 140.9, [518.0, 852.0, 1059.1], [1.76, 5.87, 10.2],
                       [1.98, 2.73, 1.74]),
          'negative': (-640.5, 140.9, [-371.34, -236.1, -354.97], [-1.96, -5.80, -9.31],
                       [2.99, 1.22, 0.47])},
}


@pytest.mark.parametrize('name', ['x', 'y'])
def test_shipped_files_are_table1_in_si(name):
    axes = load_axis_file(CONFIG / f'axis_{name}.yaml')
    assert [a.name for a in axes] == [name]
    a = axes[0]
    p = PAPER[name]
    assert a.mass == p['mass']
    assert a.friction.model == 'gaussian'
    c = a.friction.conventional
    assert_allclose([c.coulomb, c.static, c.viscous], [p['a0'] / 1000, p['a1'] / 1000, p['a2']],
                    rtol=1e-12)
    assert c.stribeck_velocity == 0.0           # no Stribeck effect seen (Sec. 3.3)
    for side in ('positive', 'negative'):
        br = getattr(a.friction.gaussian, side)
        eta0, eta1, h, b, w = p[side]
        assert br.n == 3
        assert_allclose(br.coulomb, eta0 / 1000, rtol=1e-12)
        assert_allclose(br.viscous, eta1, rtol=1e-12)
        assert_allclose(br.height, [v / 1000 for v in h], rtol=1e-12)
        assert_allclose(br.center, [v / 1000 for v in b], rtol=1e-12)
        assert_allclose(br.width, [v / 1000 for v in w], rtol=1e-12)


def test_x_file_spot_values_of_notes_5_1():
    (x,) = load_axis_file(CONFIG / 'axis_x.yaml')
    pos = x.friction.gaussian.positive
    # 768.6 "N" -> 0.7686 N; 1.76 mm/s -> 0.00176 m/s; 102.48 N s/m unchanged
    assert_allclose(pos.coulomb, 0.7686, rtol=1e-12)
    assert_allclose(pos.center[0], 0.00176, rtol=1e-12)
    assert_allclose(pos.viscous, 102.48, rtol=1e-12)
    # -4472 "N" -> -4.472 N, the largest Gaussian of x, v < 0
    assert_allclose(x.friction.gaussian.negative.height[2], -4.472, rtol=1e-12)


# --- validation errors ---------------------------------------------------------------

def _doc():
    return yaml.safe_load((CONFIG / 'axis_x.yaml').read_text())


def _axis(doc):
    return doc['/**']['ros__parameters']['x']


def _write(tmp_path, doc, name='bad.yaml'):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc))
    return path


def _delete_width(d):
    del _axis(d)['friction']['gaussian']['positive']['width']


def _negative_width(d):
    _axis(d)['friction']['gaussian']['positive']['width'][1] = -0.00182


def _short_center(d):
    _axis(d)['friction']['gaussian']['negative']['center'] = [-0.00216, -0.00591]


def _unknown_model(d):
    _axis(d)['friction']['model'] = 'lugre'


def _string_mass(d):
    _axis(d)['mass'] = '57.65'


def _positive_coulomb_on_negative(d):
    _axis(d)['friction']['gaussian']['negative']['coulomb'] = 0.7686


def _missing_mass(d):
    del _axis(d)['mass']


def _negative_viscous(d):
    _axis(d)['friction']['conventional']['viscous'] = -105.04


def _unknown_key(d):
    _axis(d)['friction']['gaussian']['positive']['heigth'] = [1.0]


def _string_in_list(d):
    _axis(d)['friction']['gaussian']['positive']['height'][0] = 'big'


@pytest.mark.parametrize('mutate, key', [
    (_delete_width, 'x.friction.gaussian.positive.width'),
    (_negative_width, 'x.friction.gaussian.positive.width[1]'),
    (_short_center, 'x.friction.gaussian.negative.center'),
    (_unknown_model, 'x.friction.model'),
    (_string_mass, 'x.mass'),
    (_positive_coulomb_on_negative, 'x.friction.gaussian.negative.coulomb'),
    (_missing_mass, 'x.mass'),
    (_negative_viscous, 'x.friction.conventional.viscous'),
    (_unknown_key, 'x.friction.gaussian.positive.heigth'),
    (_string_in_list, 'x.friction.gaussian.positive.height[0]'),
])
def test_bad_value_raises_config_error_naming_file_and_key(tmp_path, mutate, key):
    doc = _doc()
    mutate(doc)
    path = _write(tmp_path, doc)
    with pytest.raises(ConfigError) as info:
        load_axis_file(path)
    err = info.value
    assert err.key == key
    assert err.source == str(path)
    msg = str(err)
    assert str(path) in msg
    assert f"'{key}'" in msg


def test_missing_file_names_the_file(tmp_path):
    path = tmp_path / 'nope' / 'axis_z.yaml'
    with pytest.raises(ConfigError) as info:
        load_axis_file(path)
    assert str(path) in str(info.value)
    assert 'cannot be read' in str(info.value)


def test_invalid_yaml_names_the_file(tmp_path):
    path = tmp_path / 'broken.yaml'
    path.write_text('/**:\n  ros__parameters:\n    x: {mass: [57.65\n')
    with pytest.raises(ConfigError) as info:
        load_axis_file(path)
    assert str(path) in str(info.value)
    assert 'YAML' in str(info.value)


def test_file_without_axis_or_ros_parameters(tmp_path):
    path = tmp_path / 'empty.yaml'
    path.write_text('/**:\n  ros__parameters:\n    rate: 200\n')
    with pytest.raises(ConfigError, match='no axis section'):
        load_axis_file(path)
    path2 = tmp_path / 'plain.yaml'
    path2.write_text('x: {mass: 1.0}\n')
    with pytest.raises(ConfigError) as info:
        load_axis_file(path2)
    assert 'ros__parameters' in str(info.value) and str(path2) in str(info.value)


# --- saving ---------------------------------------------------------------------------

@pytest.mark.parametrize('name', ['x', 'y'])
def test_save_round_trip(tmp_path, name):
    (a,) = load_axis_file(CONFIG / f'axis_{name}.yaml')
    out = save_axis_file(tmp_path / f'axis_{name}.yaml', a, header='written by a test')
    assert out == tmp_path / f'axis_{name}.yaml'
    (b,) = load_axis_file(out)
    assert b == a
    assert out.read_text().startswith('# written by a test\n')
    # only the file itself is left: no temporary files
    assert sorted(p.name for p in tmp_path.iterdir()) == [f'axis_{name}.yaml']


def test_save_round_trip_keeps_extra_sections(tmp_path):
    doc = _doc()
    _axis(doc)['fit'] = {'rms_residual': 0.012, 'samples': 4000}
    (a,) = load_axis_file(_write(tmp_path, doc, 'in.yaml'))
    # the fit section added here and the shipped file's drive section
    assert a.extra == {'fit': {'rms_residual': 0.012, 'samples': 4000},
                       'drive': _axis(doc)['drive']}
    (b,) = load_axis_file(save_axis_file(tmp_path / 'out.yaml', a))
    assert b == a


def test_save_refuses_to_overwrite(tmp_path):
    (a,) = load_axis_file(CONFIG / 'axis_x.yaml')
    path = tmp_path / 'axis_x.yaml'
    path.write_text('keep me\n')
    with pytest.raises(FileExistsError):
        save_axis_file(path, a)
    assert path.read_text() == 'keep me\n'
    assert [p.name for p in tmp_path.iterdir()] == ['axis_x.yaml']   # no temp file left
    save_axis_file(path, a, overwrite=True)
    assert load_axis_file(path) == [a]
    assert [p.name for p in tmp_path.iterdir()] == ['axis_x.yaml']


def test_save_creates_missing_folder(tmp_path):
    (a,) = load_axis_file(CONFIG / 'axis_y.yaml')
    path = tmp_path / 'deep' / 'er' / 'axis_y.yaml'
    save_axis_file(path, a)
    assert load_axis_file(path) == [a]


def test_axis_params_from_mapping_direct():
    doc = _doc()
    a = AxisParams.from_mapping('x', _axis(doc))
    assert a.mass == 57.65
    with pytest.raises(ConfigError) as info:
        AxisParams.from_mapping('x', {'mass': 0.0, 'friction': {}})
    assert info.value.key == 'x.mass'


def test_center_on_the_wrong_side_of_zero_is_rejected(tmp_path):
    text = (CONFIG / 'axis_x.yaml').read_text()
    bad = tmp_path / 'axis_x.yaml'
    bad.write_text(text.replace('center: [-0.00216, -0.00591, -0.0139]',
                                'center: [-0.00216, 0.00591, -0.0139]'))
    with pytest.raises(ConfigError) as exc:
        load_axis_file(bad)
    msg = str(exc.value)
    assert str(bad) in msg and 'x.friction.gaussian.negative.center[1]' in msg
    assert '0.00591' in msg


def test_force_offset_is_optional_validated_and_written_back(tmp_path):
    """<axis>.force_offset [N]: absent = 0 and not written; present = kept; bad = named."""
    (a,) = load_axis_file(CONFIG / 'axis_x.yaml')
    assert a.force_offset is None and a.offset == 0.0
    assert 'force_offset' not in a.to_mapping()
    doc = yaml.safe_load((CONFIG / 'axis_x.yaml').read_text())
    doc['/**']['ros__parameters']['x']['force_offset'] = -0.125
    (tmp_path / 'a.yaml').write_text(yaml.safe_dump(doc))
    (b,) = load_axis_file(tmp_path / 'a.yaml')
    assert b.force_offset == -0.125 and b.offset == -0.125
    save_axis_file(tmp_path / 'b.yaml', b)
    assert load_axis_file(tmp_path / 'b.yaml')[0].force_offset == -0.125
    doc['/**']['ros__parameters']['x']['force_offset'] = 'a lot'
    (tmp_path / 'c.yaml').write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match=r"c\.yaml.*x\.force_offset.*must be a number"):
        load_axis_file(tmp_path / 'c.yaml')
