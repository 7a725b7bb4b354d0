"""`ros2 run aslam_tools report RUN_DIR|BAG`: regenerate report.json and report.png.

A run directory (with run.json, as the demo writes it) is reported in place by
aslam_tools.run_report. A bag (a rosbag2 directory or one .mcap file) is first read for what the
report needs (last /map, /slam/pose or /odom, /sim/ground_truth, /exploration/status); world,
seed and strategy come from the run.json beside the bag (OUT/bag/ of a demo run), from the bag's
custom data (``record --custom-data world=...``), or from --world. A bag whose last MCAP has no
footer (a killed recorder) is reported from what is on disk, with one warning line saying how
many messages were recovered. Exit 0 on success, 2 on bad input.
"""

import argparse
import json
import pathlib
import sys

import yaml

from .core.bag_run import read_bag_run

META_FROM_CUSTOM_DATA = ('world', 'world_path', 'strategy', 'seed')


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='report', description='Regenerate a run report.')
    parser.add_argument('path', help='run directory (run.json) or bag (directory or .mcap)')
    parser.add_argument('-o', '--out', help='directory for report.json/png (bag input only; '
                        'default: the run directory holding the bag, else the bag directory)')
    parser.add_argument('--world', help='world name or map YAML the run explored (bag input)')
    return parser.parse_args(argv)


def _is_bag(path):
    if path.is_file():
        return path.suffix == '.mcap'
    return (path / 'metadata.yaml').is_file() or any(path.glob('*.mcap'))


def _custom_data(bag):
    meta_file = (bag if bag.is_dir() else bag.parent) / 'metadata.yaml'
    try:
        info = yaml.safe_load(meta_file.read_text())['rosbag2_bagfile_information']
        return dict(info.get('custom_data') or {})
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return {}


def report_bag(bag, out=None, world=None):
    """Build and write the report of a bag; return (report dict, out dir)."""
    from . import run_report

    bag = pathlib.Path(bag)
    run = read_bag_run(bag)
    if run.salvage_note:
        print(f'report: warning: {run.salvage_note}', file=sys.stderr)
    holder = bag.parent
    out = pathlib.Path(out) if out else (
        holder if (holder / 'run.json').is_file() else (bag if bag.is_dir() else holder))
    meta = dict(run.meta)
    custom = _custom_data(bag)
    meta.update({k: custom[k] for k in META_FROM_CUSTOM_DATA if k in custom})
    if 'seed' in meta:
        try:
            meta['seed'] = int(meta['seed'])
        except (TypeError, ValueError):
            pass
    if (holder / 'run.json').is_file():
        meta.update(json.loads((holder / 'run.json').read_text()))
    if world:
        meta['world'] = world
    if not (meta.get('world') or meta.get('world_path')):
        raise ValueError('the bag does not say which world it explored: pass --world')
    meta.setdefault('strategy', '')
    meta.setdefault('seed', None)
    meta.setdefault('status', 'UNKNOWN')
    data = run_report.RunData(meta=meta, map_data=run.map_data,
                              map_resolution=run.map_resolution,
                              map_origin_xy=run.map_origin_xy,
                              trajectory=run.trajectory, ground_truth=run.ground_truth)
    out.mkdir(parents=True, exist_ok=True)
    if not (out / 'run.json').is_file():
        _write_inputs(out, run, meta, data)
    return run_report.write_report(out, data), out


def _write_inputs(out, run, meta, data):
    """Leave a complete run directory (run.json, map, trajectories) beside the report."""
    from aslam_common import map_io
    from aslam_slam import evaluation

    if run.map_data is not None:
        data.map_yaml_path = map_io.save_map(str(out / 'map'), run.map_data, run.map_resolution,
                                             run.map_origin_xy, origin_yaw=run.map_origin_yaw)
    if len(run.trajectory):
        evaluation.write_tum(str(out / 'trajectory.tum'), run.trajectory)
    if len(run.ground_truth):
        evaluation.write_tum(str(out / 'ground_truth.tum'), run.ground_truth)
    (out / 'run.json').write_text(json.dumps(meta, indent=2) + '\n')


def main(args=None):
    options = parse_args(sys.argv[1:] if args is None else args)
    path = pathlib.Path(options.path)
    try:
        if path.is_dir() and (path / 'run.json').is_file() and not _is_bag(path):
            from . import run_report
            report, out = run_report.report_run_dir(path), path
        elif path.exists() and _is_bag(path):
            report, out = report_bag(path, options.out, options.world)
        else:
            print(f'report: {path} is neither a run directory (run.json) nor a bag',
                  file=sys.stderr)
            return 2
    except (OSError, ValueError, KeyError) as exc:
        print(f'report: {exc}', file=sys.stderr)
        return 2
    print(f'{out / "report.json"}: {report.get("status")}, coverage '
          f'{report.get("coverage_pct")} %, {report.get("iterations")} iterations')
    print(f'{out / "report.png"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
