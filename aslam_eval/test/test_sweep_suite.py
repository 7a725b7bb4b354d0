"""The standard and smoke suites: which worlds, how many with people, where the maps come from."""

import collections
import pathlib

import pytest

from aslam_eval import suite
from aslam_eval.sweeps import jobs

SHARED = suite.shared_dir()


def test_standard_suite_is_every_shared_map_and_100_generated_worlds():
    s = suite.standard()
    maps = sorted(str(p) for p in (SHARED / 'data' / 'maps').glob('*.yaml'))
    assert len(maps) >= 6
    assert list(s.worlds[:len(maps)]) == maps
    specs = [jobs.parse_world(w, set()) for w in s.worlds]
    gen = [w for w in specs if w.kind == 'gen']
    assert len(gen) == 100 and len(specs) == len(maps) + 100
    assert collections.Counter(w.name for w in gen) == dict.fromkeys(jobs.GEN_KINDS, 25)
    assert len({w.seed for w in gen}) == 100
    assert [w.people for w in gen].count(None) == 90
    assert {w.people for w in gen if w.people is not None} == {suite.PEOPLE}
    assert s.strategies == ('paper', 'nearest', 'explore_lite', 'info_gain', 'aslam')
    assert s.seeds == (0,)
    assert suite.standard().worlds == s.worlds          # fixed, not drawn afresh


def test_smoke_suite_is_ten_small_worlds():
    s = suite.smoke()
    specs = [jobs.parse_world(w, set()) for w in s.worlds]
    assert len(specs) == 10 and all(w.kind == 'gen' for w in specs)
    assert all(w.size_m == suite.SMOKE_SIZE_M for w in specs)
    assert sum(w.people is not None for w in specs) == 1
    assert 1 <= len(s.strategies) <= 2 and 'nearest' in s.strategies


def test_shared_dir_option_then_env_then_beside_the_repo(monkeypatch, tmp_path):
    monkeypatch.delenv('ASLAM_SHARED', raising=False)
    assert suite.shared_dir() == suite.repository_root().parent / 'shared'
    assert (suite.repository_root() / 'aslam_eval' / 'package.xml').is_file()
    monkeypatch.setenv('ASLAM_SHARED', str(tmp_path))
    assert suite.shared_dir() == tmp_path
    assert suite.shared_dir('/x') == pathlib.Path('/x')
    with pytest.raises(ValueError, match='no map YAML files'):
        suite.standard()


def test_listing(capsys):
    assert suite.main(['--suite', 'smoke']) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith('smoke: 10 worlds × 2 strategies') and len(out) == 11
    assert suite.main(['--shared', '/no/such']) == 2
    assert capsys.readouterr().err.startswith('suite: ')
