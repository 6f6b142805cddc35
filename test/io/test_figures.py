"""save_figure: the PNG appears whole or not at all."""

from __future__ import annotations

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from feeddrive_ros.io.figures import save_figure  # noqa: E402


def test_save_figure_writes_the_png_and_leaves_no_temporary_file(tmp_path):
    fig = plt.figure()
    plt.plot([0, 1], [1, 0])
    path = save_figure(fig, tmp_path / 'a.png', dpi=40)
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert [p.name for p in tmp_path.iterdir()] == ['a.png']
    assert not plt.fignum_exists(fig.number)                    # closed


def test_a_failed_save_keeps_the_old_file(tmp_path):
    (tmp_path / 'a.png').write_bytes(b'old')
    fig = plt.figure()

    def broken(*args, **kwargs):
        raise RuntimeError('renderer failed')
    fig.savefig = broken
    with pytest.raises(RuntimeError, match='renderer failed'):
        save_figure(fig, tmp_path / 'a.png')
    assert (tmp_path / 'a.png').read_bytes() == b'old'
    assert [p.name for p in tmp_path.iterdir()] == ['a.png']
