"""The suite's rule "nothing skips" (test/conftest.py): a skip or xfail fails the run,
deselection does not. Each case runs pytest on a small file with this suite's conftest."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

CONFTEST = Path(__file__).with_name('conftest.py')

CASES = '''
import pytest

def test_passes():
    assert True

def test_skipped_inside():
    pytest.skip('the machine is busy')

@pytest.mark.skipif(True, reason='never here')
def test_skipif():
    pass

@pytest.mark.xfail(reason='known bug')
def test_xfail():
    assert False

@pytest.mark.xfail(reason='fixed meanwhile')
def test_xpass():
    assert True

@pytest.fixture
def skipping_fixture():
    pytest.skip('no rig')

def test_skip_in_a_fixture(skipping_fixture):
    pass
'''


def run(tmp_path, source: str, *args: str) -> subprocess.CompletedProcess:
    (tmp_path / 'pytest.ini').write_text('[pytest]\n')         # rootdir here, not the repo
    (tmp_path / 'conftest.py').write_text(CONFTEST.read_text())
    (tmp_path / 'test_cases.py').write_text(source)
    return subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                           'test_cases.py', *args], cwd=tmp_path, capture_output=True,
                          text=True, timeout=60)


def test_a_run_with_only_passing_tests_passes(tmp_path):
    r = run(tmp_path, CASES, '-k', 'test_passes')
    assert r.returncode == 0, r.stdout + r.stderr
    assert '1 passed, 5 deselected' in r.stdout            # deselected is not skipped
    assert 'did not run' not in r.stdout


@pytest.mark.parametrize('name, kind, reason', [
    ('test_skipped_inside', 'skipped', 'the machine is busy'),
    ('test_skipif', 'skipped', 'never here'),
    ('test_xfail', 'xfailed', 'known bug'),
    ('test_xpass', 'xpassed', 'fixed meanwhile'),
    ('test_skip_in_a_fixture', 'skipped', 'no rig')])
def test_each_kind_of_not_running_fails_the_run_and_is_named(tmp_path, name, kind, reason):
    r = run(tmp_path, CASES, '-k', f'test_passes or {name}')
    assert r.returncode == 1, r.stdout + r.stderr
    assert 'tests that did not run' in r.stdout
    assert f'test_cases.py::{name}: {kind} ({reason})' in r.stdout, r.stdout


def test_a_skip_on_a_worker_fails_the_run(tmp_path):
    """The suite runs on pytest-xdist workers (pytest.ini): their reports reach the hooks."""
    r = run(tmp_path, CASES, '-n', '2', '-k', 'test_passes or test_skipped_inside')
    assert r.returncode == 1, r.stdout + r.stderr
    assert 'test_cases.py::test_skipped_inside: skipped (the machine is busy)' in r.stdout


def test_a_module_skipped_at_collection_fails_the_run(tmp_path):
    r = run(tmp_path, "import pytest\npytest.importorskip('no_such_module_here')\n\n"
                      "def test_never():\n    pass\n")
    assert r.returncode == 1, r.stdout + r.stderr
    assert 'skipped at collection' in r.stdout and 'no_such_module_here' in r.stdout


def test_a_failing_run_keeps_its_status(tmp_path):
    r = run(tmp_path, 'def test_fails():\n    assert False\n')
    assert r.returncode == 1 and '1 failed' in r.stdout


def test_no_test_file_asks_for_a_skip_or_xfail():
    """The rule at the source: no pytest.skip / skipif / xfail / importorskip in test/."""
    words = ('pytest.' + 'skip', 'mark.' + 'skipif', 'mark.' + 'xfail', 'pytest.' + 'xfail',
             'importor' + 'skip')
    me = Path(__file__).resolve()
    found = [f'{p.relative_to(CONFTEST.parent)}:{i}: {line.strip()}'
             for p in sorted(CONFTEST.parent.rglob('*.py')) if p.resolve() != me
             for i, line in enumerate(p.read_text().splitlines(), 1)
             if any(w in line for w in words)]
    assert not found, '\n'.join(found)
