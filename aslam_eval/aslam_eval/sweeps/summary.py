"""summary.html and its PNG plots: per strategy coverage, path / oracle, collisions, failures.

Plain HTML (no scripts): a p5 / median / p90 table per strategy, four plots made with
matplotlib's Agg backend, a table per world (median coverage and real-time factor), and a
table of every run linking to its report.png (paths relative to the sweep folder, so the
folder can be moved or served as it is).
"""

import html
import os
import pathlib

from aslam_eval.sweeps import results

PLOTS = (('reachable_coverage_pct', 'coverage.png',
          'coverage of the reachable free space (reachable_coverage_pct, %)'),
         ('path_over_oracle', 'path_over_oracle.png', 'exploration path / oracle tour'),
         ('collisions', 'collisions.png', 'collisions per run'))
RUN_COLUMNS = ('world_label', 'strategy', 'seed', 'status', 'coverage_pct',
               'reachable_coverage_pct', 'iterations', 'path_length_m', 'path_over_oracle',
               'collisions', 'ate_rmse_m', 'finished_at_home', 'pose_source', 'people',
               'wall_duration_s', 'message')


def fmt(value, digits=2):
    """Return a table cell's text: '–' for None, floats to digits decimals."""
    if value is None:
        return '–'
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    if isinstance(value, float):
        return f'{value:.{digits}f}'
    return str(value)


def _box_plot(groups, key, path, title):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    names = list(groups)
    data = [[float(r[key]) for r in groups[s] if r.get(key) is not None] for s in names]
    fig, ax = plt.subplots(figsize=(max(4.0, 1.4 * len(names) + 2), 3.6))
    for i, values in enumerate(data, 1):
        if values:
            ax.boxplot([values], positions=[i], widths=0.5, whis=(5, 95), showfliers=False)
            jitter = [i + 0.18 * ((k * 0.618) % 1.0 - 0.5) for k in range(len(values))]
            ax.plot(jitter, values, '.', alpha=0.5, color='tab:blue')
        else:
            ax.text(i, 0.5, 'no data', ha='center', transform=ax.get_xaxis_transform())
    ax.set_xticks(range(1, len(names) + 1), [str(n) for n in names])
    ax.set_xlim(0.4, len(names) + 0.6)
    ax.set_title(title)
    ax.grid(axis='y', alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _failure_plot(groups, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    names = list(groups)
    statuses = sorted({r.get('status') or '?' for g in groups.values() for r in g
                       if results.failed(r)})
    fig, ax = plt.subplots(figsize=(max(4.0, 1.4 * len(names) + 2), 3.6))
    bottom = [0] * len(names)
    for status in statuses:
        counts = [sum((r.get('status') or '?') == status for r in groups[s]) for s in names]
        ax.bar(range(len(names)), counts, bottom=bottom, label=status)
        bottom = [b + c for b, c in zip(bottom, counts)]
    ax.set_xticks(range(len(names)), [str(n) for n in names])
    ax.set_title('failed runs (status other than DONE)')
    if statuses:
        ax.legend(fontsize='small')
    else:
        ax.text(0.5, 0.5, 'none', ha='center', transform=ax.transAxes)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _stats_table(stats):
    head = ['strategy', 'runs', 'done', 'failures', 'sweep errors', 'collisions total',
            'pose']
    lines = ['<table>', '<tr>' + ''.join(f'<th>{h}</th>' for h in head) + '</tr>']
    for s in stats:
        cells = [s['strategy'], s['runs'], s['done'], s['failures'], s['sweep_errors'],
                 s['collisions_total'], ', '.join(s['pose_sources'])]
        lines.append('<tr>' + ''.join(f'<td>{html.escape(fmt(c))}</td>' for c in cells) +
                     '</tr>')
    lines.append('</table>')
    metrics = ('coverage_pct', 'reachable_coverage_pct', 'path_over_oracle', 'collisions',
               'iterations', 'path_length_m', 'wall_duration_s')
    lines += ['<table>', '<tr><th>strategy</th><th>metric</th><th>n</th><th>p5</th>'
              '<th>median</th><th>p90</th></tr>']
    for s in stats:
        for key in metrics:
            d = s[key]
            lines.append(f'<tr><td>{html.escape(str(s["strategy"]))}</td><td>{key}</td>'
                         f'<td>{d["n"]}</td><td>{fmt(d["p5"])}</td><td>{fmt(d["median"])}</td>'
                         f'<td>{fmt(d["p90"])}</td></tr>')
    lines.append('</table>')
    return lines


def _worlds_table(rows):
    head = ('world', 'runs', 'failures', 'coverage median', 'real-time factor median',
            'sim / CPU median', 'oracle tour m', 'wall median s')
    keys = ('world', 'runs', 'failures', 'coverage_median', 'realtime_factor_median',
            'cpu_realtime_factor_median', 'oracle_tour_m', 'wall_median_s')
    lines = ['<table>', '<tr>' + ''.join(f'<th>{h}</th>' for h in head) + '</tr>']
    for w in results.world_stats(rows):
        lines.append('<tr>' + ''.join(f'<td>{html.escape(fmt(w[k], 1))}</td>' for k in keys) +
                     '</tr>')
    lines.append('</table>')
    return lines


def _runs_table(rows, out_dir):
    lines = ['<table>', '<tr><th>#</th>' +
             ''.join(f'<th>{c}</th>' for c in RUN_COLUMNS) + '<th>report</th></tr>']
    for i, row in enumerate(rows, 1):
        cls = ' class="bad"' if results.failed(row) else ''
        cells = ''.join(f'<td>{html.escape(fmt(row.get(c)))}</td>' for c in RUN_COLUMNS)
        png = row.get('report_png')
        if png:
            rel = html.escape(os.path.relpath(png, out_dir))
            link = f'<a href="{rel}">report.png</a>'
        else:
            link = '–'
        lines.append(f'<tr{cls}><td>{i}</td>{cells}<td>{link}</td></tr>')
    lines.append('</table>')
    return lines


STYLE = ('body{font-family:sans-serif;margin:1.5em}table{border-collapse:collapse;'
         'margin:0.8em 0}td,th{border:1px solid #bbb;padding:2px 6px;font-size:90%;'
         'text-align:right}th{background:#eee}tr.bad td{background:#fde}img{margin:4px}')


def write(rows, out_dir, title='aslam sweep', notes=''):
    """Write out_dir/summary.html and its PNGs from the rows; return the HTML path."""
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = list(rows)
    groups = results.by_strategy(rows)
    images = []
    if rows:
        for key, name, label in PLOTS:
            _box_plot(groups, key, out_dir / name, label)
            images.append(name)
        _failure_plot(groups, out_dir / 'failures.png')
        images.append('failures.png')
    stats = results.strategy_stats(rows)
    body = [f'<h1>{html.escape(title)}</h1>',
            f'<p>{len(rows)} runs, {sum(results.failed(r) for r in rows)} not DONE. '
            f'{html.escape(notes)}</p>',
            '<p>Data: <a href="results.csv">results.csv</a>, '
            '<a href="results.json">results.json</a>.</p>',
            '<h2>Per strategy</h2>', *_stats_table(stats),
            '<div>' + ''.join(f'<img src="{n}" alt="{n}">' for n in images) + '</div>',
            '<h2>Per world</h2>', '<p>Real-time factor: simulated over wall seconds of a '
            'run.</p>', *_worlds_table(rows),
            '<h2>Every run</h2>', *_runs_table(rows, out_dir)]
    text = ('<!DOCTYPE html>\n<html><head><meta charset="utf-8">'
            f'<title>{html.escape(title)}</title><style>{STYLE}</style></head><body>\n' +
            '\n'.join(body) + '\n</body></html>\n')
    path = out_dir / 'summary.html'
    path.write_text(text, encoding='utf-8')
    return path
