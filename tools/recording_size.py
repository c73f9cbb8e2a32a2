"""How large a recording is: bytes per minute in all and per topic (issue 17's closing figure).

    python tools/recording_size.py reports/replay10/recording reports/f8/recording \
        --labels replay figure8 --out docs/results/recording_size

Reads each ROS 2 bag (the MCAP recordings ``piaug replay --record`` and ``piaug figure8
--record`` write) with rosbags: the bytes on disk (every file of the bag folder), the
recorded span (first to last message), and per topic the message count and the serialized
bytes. Writes ``<out>.md`` (a table per recording) and ``<out>.json``; paths in them are
relative to the working directory.
"""

import argparse
import json
import os
import pathlib
import sys
from typing import Dict, List

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent))

from piaug_nav.core.data.dataset import relative  # noqa: E402


def measure(bag: pathlib.Path) -> Dict:
    """Return {'bytes', 'seconds', 'mb_per_minute', 'topics': {topic: {count, bytes}}}."""
    from rosbags.rosbag2 import Reader
    on_disk = sum(f.stat().st_size for f in bag.iterdir() if f.is_file())
    topics: Dict[str, Dict] = {}
    first = last = None
    with Reader(bag) as reader:
        for connection, stamp, raw in reader.messages():
            entry = topics.setdefault(connection.topic, {'type': connection.msgtype,
                                                         'count': 0, 'bytes': 0})
            entry['count'] += 1
            entry['bytes'] += len(raw)
            first = stamp if first is None else min(first, stamp)
            last = stamp if last is None else max(last, stamp)
    seconds = (last - first) / 1e9 if first is not None else 0.0
    return {'bag': relative(bag), 'bytes': on_disk, 'seconds': seconds,
            'mb_per_minute': on_disk / 1e6 / (seconds / 60.0) if seconds > 0 else None,
            'topics': dict(sorted(topics.items(), key=lambda kv: -kv[1]['bytes']))}


def markdown(results: List[Dict], labels: List[str], command: str) -> str:
    """Return the tables."""
    lines = ['# Recording size (MCAP, uncompressed)', '', f'Produced by `{command}`.', '']
    for label, r in zip(labels, results):
        rate = f'{r["mb_per_minute"]:.1f}' if r['mb_per_minute'] else '-'
        lines += [f'## {label}: `{r["bag"]}`', '',
                  f'{r["bytes"] / 1e6:.1f} MB on disk for {r["seconds"]:.1f} s recorded: '
                  f'**{rate} MB per minute**.', '',
                  '| topic | type | messages | MB | share % | KB per message |',
                  '|---|---|---|---|---|---|']
        payload = sum(t['bytes'] for t in r['topics'].values()) or 1
        for topic, t in r['topics'].items():
            lines.append(f'| `{topic}` | {t["type"]} | {t["count"]} | {t["bytes"] / 1e6:.2f} | '
                         f'{100 * t["bytes"] / payload:.1f} | '
                         f'{t["bytes"] / 1e3 / max(t["count"], 1):.1f} |')
        lines.append('')
    return '\n'.join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('bags', nargs='+', help='ROS 2 bag folders (recordings)')
    parser.add_argument('--labels', nargs='*', default=None, help='one name per bag')
    parser.add_argument('--out', required=True, help='output stem (.md and .json)')
    args = parser.parse_args(argv)
    labels = args.labels or [pathlib.Path(b).parent.name for b in args.bags]
    if len(labels) != len(args.bags):
        parser.error('give one --labels entry per bag')
    bags = [pathlib.Path(b) for b in args.bags]
    for bag in bags:
        if not (bag / 'metadata.yaml').is_file():
            parser.error(f'{bag} is not a ROS 2 bag folder (no metadata.yaml)')
    results = [measure(bag) for bag in bags]
    command = 'python tools/recording_size.py ' + ' '.join(
        [relative(b) for b in bags] + ['--labels', *labels, '--out', relative(args.out)])
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix('.md').write_text(markdown(results, labels, command))
    out.with_suffix('.json').write_text(json.dumps(
        {'command': command, 'recordings': dict(zip(labels, results))}, indent=1))
    for label, r in zip(labels, results):
        print(f'{label}: {r["bytes"] / 1e6:.1f} MB, {r["seconds"]:.1f} s, '
              f'{r["mb_per_minute"] or 0:.1f} MB/min', file=sys.stderr)
    return 0


if __name__ == '__main__':
    os.environ.setdefault('OMP_NUM_THREADS', '1')
    sys.exit(main())
