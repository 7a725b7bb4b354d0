"""`ros2 run aslam_slam offline_slam`: the SLAM core over a recorded log, as fast as it goes.

    offline_slam --carmen LOG | --breezy DAT | --bag DIR [--no-odom] [--no-global-pass] --out DIR

Writes DIR/trajectory.tum (t x y z qx qy qz qw), DIR/map.pgm + map.yaml (nav2 map_server)
and DIR/report.json (scans, processing seconds and real-time factor, both counting the
global pass, per-scan timing percentiles; for text logs what the reader skipped or repaired:
``skipped_lines`` and the first ``skipped_line_numbers``, ``backward_stamps`` dropped,
``respaced_stamps``, the same for odometry, also said in one warning line). A file that
cannot be read, or holds nothing to map, exits with code 2 and one line naming it. Scans
alone, a global pass (wide loop search, robust optimisation) runs after the last scan (Intel:
~13 s for 910 scans; ``--no-global-pass`` skips it). Settings are the slam node's parameters:
``--params slam.yaml`` (a ROS parameter file) and ``--set name=value`` override the defaults.
"""

import argparse
import json
import sys

import yaml

from aslam_common.params import ParameterError
from aslam_common.ros.params import values_from_yaml
from aslam_slam import pipeline
from aslam_slam.config import NODES, slam_config
from aslam_slam.datasets import log_quirks


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad option in one line (exit code 2), without the usage."""

    def error(self, message):
        self.exit(2, f'{self.prog}: {message} (see {self.prog} --help)\n')


def _count(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a whole number: {text!r}') from None
    if value < 0:
        raise argparse.ArgumentTypeError(f'must be >= 0, got {value}')
    return value


def _parse_args(argv):
    p = _Parser(prog='offline_slam', description=__doc__.split('\n')[0])
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument('--carmen', metavar='LOG', help='CARMEN log (.log, .clf, .gz)')
    src.add_argument('--breezy', metavar='DAT', help='BreezySLAM .dat log')
    src.add_argument('--bag', metavar='DIR', help='rosbag2 bag with /scan and /odom')
    p.add_argument('--out', required=True, metavar='DIR', help='output directory')
    p.add_argument('--no-odom', action='store_true', help='ignore odometry: scans alone')
    p.add_argument('--no-global-pass', action='store_true',
                   help='skip the global pass after the last scan (scans alone)')
    p.add_argument('--params', metavar='YAML', help='ROS parameter file (slam: ros__parameters)')
    p.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                   help='override one slam parameter (YAML value syntax)')
    p.add_argument('--first', type=_count, default=0, help='first scan to use (>= 0)')
    p.add_argument('--count', type=_count, default=0, help='number of scans (0 = all)')
    p.add_argument('--scan-topic', default='/scan')
    p.add_argument('--odom-topic', default='/odom')
    return p.parse_args(argv)


def _load_params(args):
    """Return {name: value} from --params (the node's YAML) and --set, checked by name."""
    values = values_from_yaml(args.params, 'slam', NODES['slam']) if args.params else {}
    for item in args.set:
        name, _, text = item.partition('=')
        values[name.strip()] = yaml.safe_load(text)
    return values


def _read(args):
    if args.carmen:
        from aslam_slam.datasets import carmen
        return carmen.read(args.carmen)
    if args.breezy:
        from aslam_slam.datasets import breezy
        return breezy.read(args.breezy)
    from aslam_slam.datasets import rosbag
    return rosbag.read(args.bag, args.scan_topic, args.odom_topic)


def _input_quirks(recording):
    """Return what the reader skipped or repaired (report.json keys) for a text log."""
    keys = ('skipped_lines', 'skipped_line_numbers', 'skip_reasons', 'backward_stamps',
            'backward_stamp_lines', 'respaced_stamps', 'odom_backward_stamps',
            'odom_respaced_stamps')
    return {k: recording.notes[k] for k in keys if k in recording.notes}


def main(argv=None):
    args = _parse_args(sys.argv[1:] if argv is None else argv)
    try:
        values = _load_params(args)
        config = slam_config(values)        # the live node's own settings are ignored here
    except (ParameterError, yaml.YAMLError) as exc:
        print(f'offline_slam: invalid configuration: {exc}', file=sys.stderr)
        return 2
    source = args.carmen or args.breezy or args.bag
    try:
        recording = _read(args)
    except (OSError, ValueError) as exc:
        print(f'offline_slam: cannot read the recording: {exc}', file=sys.stderr)
        return 2
    if recording.notes.get('salvage'):
        print(f'offline_slam: warning: {recording.notes["salvage"]}', file=sys.stderr)
    quirks = _input_quirks(recording)
    said = log_quirks.summary(quirks)
    if args.first or args.count:
        recording = recording.subset(args.first, args.count or len(recording.scans))
    if not recording.scans:
        print(f'offline_slam: {source}: the recording has no scans' + (f' ({said})' if said
                                                                        else ''),
              file=sys.stderr)
        return 2
    if said:
        print(f'offline_slam: warning: {source}: {said}', file=sys.stderr)
    initial = config.initial_pose if 'initial_pose' in values else None
    result = pipeline.run(recording, config, use_odometry=not args.no_odom,
                          initial_pose=initial, finalize=not args.no_global_pass,
                          progress=lambda line: print(f'offline_slam: {line}', file=sys.stderr,
                                                      flush=True))
    if result.slam.scans_processed == 0 or result.slam.keyframes == 0:
        print(f'offline_slam: {source}: none of its {len(recording.scans)} scans has enough '
              f'returns between range_min_m {config.range_min_m} and range_max_m '
              f'{config.range_max_m} m: nothing to map', file=sys.stderr)
        return 2
    data = pipeline.write_outputs(args.out, result, recording, extra=quirks)
    print(json.dumps({k: data[k] for k in ('scans', 'keyframes', 'loop_closures',
                                           'processing_s', 'real_time_factor', 'global_pass_s')},
                     default=float))
    return 0


if __name__ == '__main__':
    sys.exit(main())
