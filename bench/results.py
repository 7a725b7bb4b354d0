"""Write one bench's figures to bench/results/<bench>.json, with the machine they came from.

Every bench calls ``write(bench_name, rows, baseline, notes)`` after printing its table.
The file holds ``{"bench", "rows": [...], "baseline": {...}, "notes", "machine": {...},
"command", "timestamp"}``; ``rows`` is a list of dicts with the same keys (the table's
columns, in order). scripts/gen_benchmarks.py turns the committed files into
docs/benchmarks.md.
"""

import datetime
import json
import os
import pathlib
import platform
import shlex
import sys

RESULTS = pathlib.Path(__file__).resolve().parent / 'results'


def cpu_model():
    """Return the CPU model name from /proc/cpuinfo (platform.processor() elsewhere)."""
    try:
        for line in pathlib.Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine():
    """Return the facts that make two runs' figures comparable (or not)."""
    return {'cpu': cpu_model(), 'cores': os.cpu_count(),
            'python': platform.python_version(), 'system': platform.system(),
            'load_average_1min': round(os.getloadavg()[0], 2)}


def command(argv=None):
    """Return the command line that ran this bench, relative to the repository root."""
    argv = list(sys.argv if argv is None else argv)
    script = pathlib.Path(argv[0]).resolve() if argv else None
    root = RESULTS.parent.parent
    if script is not None and script.is_relative_to(root):
        argv[0] = str(script.relative_to(root))
    return shlex.join(['python', *argv])


def _plain(value):
    """Return value as JSON-friendly Python (numpy scalars and tuples become plain types)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, 'item') and callable(value.item):
        value = value.item()
    if isinstance(value, float):
        return round(value, 6)
    return value


def write(bench_name, rows, baseline=None, notes='', argv=None):
    """Write bench/results/<bench_name>.json; return its path.

    rows: list of dicts, one per table line (same keys, in column order);
    baseline: what the figures are compared with (name -> value or description);
    notes: one or a few sentences on how to read the table.
    """
    doc = {'bench': bench_name, 'rows': _plain(rows), 'baseline': _plain(baseline or {}),
           'notes': notes, 'machine': machine(), 'command': command(argv),
           'timestamp': datetime.datetime.now(datetime.timezone.utc).strftime(
               '%Y-%m-%dT%H:%M:%SZ')}
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f'{bench_name}.json'
    path.write_text(json.dumps(doc, indent=2, ensure_ascii=False) + '\n', encoding='utf-8')
    print(f'(results written to {path.relative_to(RESULTS.parent.parent)})')
    return path
