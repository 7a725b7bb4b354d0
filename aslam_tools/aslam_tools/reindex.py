"""`ros2 run aslam_tools reindex BAG_DIR`: make a salvaged bag complete again.

For a bag whose MCAP files lack a footer, summary or chunk indexes (a recorder killed with
SIGKILL, a disk that filled up), as ``ros2 bag reindex`` does: every file that is not complete
is rewritten from its intact chunks (schemas, channels with their QoS metadata, messages with
their log/publish times and sequence numbers, chunk and message indexes, statistics, the
``rosbag2`` metadata record, footer), and metadata.yaml is rebuilt from what the files hold.
Complete files are left as they are. Each new file is written to a temporary name, synced and
then swapped in; the original is kept beside it as ``NAME.mcap.bak`` (metadata.yaml as
``metadata.yaml.bak``) unless ``--no-backup``. The result is checked with rosbags and with the
mcap library's indexed reader before the command reports success.
Exit 0 on success, 1 if the check fails, 2 on bad input.
"""

import argparse
import os
import pathlib
import sys

from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
import yaml

from aslam_slam.datasets.mcap_salvage import SalvagedBag
from aslam_slam.datasets.rosbag import BagError, open_bag, storage_files

from .core import qos_yaml
from .core.bag_writer import LIBRARY, FileRecord, TopicRecord, bag_metadata, write_metadata_yaml
from .core.schemas import MessageDefinition


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='reindex', description=__doc__.split('\n')[0])
    parser.add_argument('bag', help='bag directory (its .mcap files and metadata.yaml)')
    parser.add_argument('--no-backup', action='store_true',
                        help='do not keep the originals as .bak files')
    parser.add_argument('--compression', default='zstd', choices=['zstd', 'lz4', 'none'],
                        help='chunk compression of rewritten files (default zstd)')
    return parser.parse_args(argv)


def _old_metadata(bag_dir):
    try:
        info = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())
        return dict(info['rosbag2_bagfile_information'])
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError):
        return {}


def _topic_record(conn, schema, metadata):
    try:
        profiles = tuple(qos_yaml.load_profiles(metadata.get('offered_qos_profiles', '')))
    except ValueError:
        profiles = ()
    name, encoding, text = schema if schema is not None else (conn.msgtype, '', b'')
    definition = MessageDefinition(name, encoding, text.decode('utf-8', 'replace'),
                                   metadata.get('topic_type_hash', conn.digest or ''))
    return TopicRecord(conn.topic, conn.msgtype, definition, profiles)


def _count(salvage, index, path, topics):
    """Return the FileRecord of file `index` (counts, time span); add its topics to topics."""
    record = FileRecord(path.name)
    for conn, log_ns, _, _, _ in salvage.records(index):
        if conn.topic not in topics:
            topics[conn.topic] = _topic_record(conn, *salvage.raw_channels[conn.id])
        topics[conn.topic].message_count += 1
        record.message_count += 1
        record.start_ns = min(record.start_ns, log_ns)
        record.end_ns = max(record.end_ns, log_ns)
    return record


def _write_file(salvage, index, target, compression, serialized_metadata):
    """Write file `index` of the salvaged bag as a complete, indexed MCAP at target."""
    with open(target, 'wb') as f:
        writer = McapWriter(f, chunk_size=1 << 20, compression=compression, enable_crcs=True)
        writer.start(profile='ros2', library=LIBRARY)
        channels = {}
        for conn, log_ns, publish_ns, sequence, data in salvage.records(index):
            if conn.id not in channels:
                schema, metadata = salvage.raw_channels[conn.id]
                schema_id = 0
                if schema is not None:
                    schema_id = writer.register_schema(name=schema[0], encoding=schema[1],
                                                       data=schema[2])
                channels[conn.id] = writer.register_channel(
                    topic=conn.topic, message_encoding=conn.ext.serialization_format or 'cdr',
                    schema_id=schema_id, metadata=metadata)
            writer.add_message(channels[conn.id], log_time=log_ns, data=data,
                               publish_time=publish_ns, sequence=sequence)
        writer.add_metadata('rosbag2', {'serialized_metadata': serialized_metadata})
        writer.finish()
        f.flush()
        os.fsync(f.fileno())


def check(bag_dir, expected):
    """Read the bag with rosbags and every file with mcap's indexed reader; return problems."""
    problems = []
    reader, note = open_bag(bag_dir)
    with reader:
        if note or reader.message_count != expected:
            problems.append(f'rosbags reads {reader.message_count} of {expected} messages')
    for path in storage_files(bag_dir)[0]:
        with open(path, 'rb') as f:
            summary = make_reader(f).get_summary()
        if summary is None or summary.statistics is None or not summary.chunk_indexes \
                and summary.statistics.message_count:
            problems.append(f'{path.name} has no summary or chunk index')
    return problems


def reindex(bag_dir, backup=True, compression='zstd', progress=print):
    """Rewrite the incomplete files of a bag and its metadata.yaml; return (messages, files)."""
    bag_dir = pathlib.Path(bag_dir)
    if not bag_dir.is_dir():
        raise BagError(f'{bag_dir} is not a bag directory')
    files, _ = storage_files(bag_dir)
    if any(p.suffix != '.mcap' for p in files):
        raise BagError(f'{bag_dir}: only MCAP bags can be reindexed')
    old = _old_metadata(bag_dir)
    custom, distro = old.get('custom_data'), old.get('ros_distro', 'jazzy')
    kind = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
            'none': CompressionType.NONE}[compression]
    salvage = SalvagedBag(files)
    topics, rewritten = {}, []
    try:
        records = [_count(salvage, index, path, topics) for index, path in enumerate(files)]
        metadata = bag_metadata(topics.values(), records, custom, distro)
        serialized = yaml.safe_dump(metadata, sort_keys=False)
        for index, (path, info) in enumerate(zip(files, salvage.files)):
            if info.complete and not info.problem:
                continue
            for suffix in ('.bak', '.reindex.tmp'):
                if backup and path.with_name(path.name + suffix).exists():
                    raise BagError(f'{path.with_name(path.name + suffix)} exists: move it away')
            tmp = path.with_name(path.name + '.reindex.tmp')
            progress(f'reindex: {path.name}: {info.message_count} messages'
                     f' ({info.problem or "no footer"})')
            _write_file(salvage, index, tmp, kind, serialized)
            rewritten.append((path, tmp))
    finally:
        salvage.close()
    for path, tmp in rewritten:
        if backup:
            os.replace(path, path.with_name(path.name + '.bak'))
        os.replace(tmp, path)
    meta_path = bag_dir / 'metadata.yaml'
    if backup and meta_path.is_file():
        os.replace(meta_path, bag_dir / 'metadata.yaml.bak')
    write_metadata_yaml(bag_dir, metadata)
    return metadata['message_count'], len(rewritten)


def main(args=None):
    options = parse_args(sys.argv[1:] if args is None else args)
    try:
        total, rewritten = reindex(options.bag, not options.no_backup, options.compression)
    except BagError as exc:
        print(f'reindex: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:
        print(f'reindex: {options.bag}: {exc}', file=sys.stderr)
        return 2
    problems = check(pathlib.Path(options.bag), total)
    if problems:
        print(f'reindex: {options.bag}: check failed: {"; ".join(problems)}', file=sys.stderr)
        return 1
    kept = '' if options.no_backup or not rewritten else ', originals kept as *.bak'
    print(f'reindex: {options.bag}: {total} messages, {rewritten} file(s) rewritten{kept}; '
          'complete and indexed (rosbags and mcap read it)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
