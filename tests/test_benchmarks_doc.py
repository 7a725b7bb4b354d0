"""docs/benchmarks.md is what scripts/gen_benchmarks.py makes of the committed bench results."""

import json
import subprocess
import sys

from aslam_testing import ROOT


def test_benchmarks_doc_is_current():
    run = subprocess.run([sys.executable, str(ROOT / 'scripts' / 'gen_benchmarks.py'), '--check'],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr


def test_every_result_file_has_the_shared_shape():
    for path in sorted((ROOT / 'bench' / 'results').glob('*.json')):
        doc = json.loads(path.read_text(encoding='utf-8'))
        assert doc['bench'] == path.stem, path.name
        assert (ROOT / 'bench' / f'{path.stem}.py').is_file(), f'{path.name}: no such bench'
        assert isinstance(doc['rows'], list) and doc['rows'], path.name
        assert all(isinstance(row, dict) for row in doc['rows']), path.name
        assert isinstance(doc['baseline'], dict), path.name
        assert {'cpu', 'cores', 'python'} <= set(doc['machine']), path.name
        assert doc['command'].startswith(f'python bench/{path.stem}.py'), path.name
