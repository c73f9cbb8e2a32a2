"""What ``piaug inspect`` finds in a bag: topics, streams, conventions, readiness for extract.

One pass over the bag's records: counts, rates and the largest gap per topic from the bag's
receive times (no decoding), the first image's encoding and size and the first cloud's
fields (decoded), and every odometry message (decoded) for the conventions detectors
(``data.conventions``). The streams ``extract`` needs are those of its parameters.
"""

from typing import Dict, List, Tuple

import numpy as np

from piaug_nav.core.data import bagread, conventions as conv
from piaug_nav.core.data.config import ExtractConfig
from piaug_nav.core.data.extract import sim_conventions, sim_metadata

NS = 1e-9


def _streams(config: ExtractConfig) -> Dict[str, Tuple[str, float]]:
    """Return {stream: (topic, max_age s)} of what extract reads from a bag."""
    c = config
    out = {'odometry': (c.odometry.topic, c.odometry.max_age),
           'steering feedback': (c.steering.topic, c.steering.max_age),
           'cmd': (c.cmd.topic, c.cmd.max_age)}
    if c.image.topic:
        out['FPV image'] = (c.image.topic, c.image.max_age)
    if c.maps.source in ('auto', 'lidar'):  # a bag's own map topics are refused
        out['lidar'] = (c.maps.lidar_topic, c.maps.max_age)
    return out


def _problems(topics: Dict[str, Dict], needed: Dict[str, str], present: Dict[str, bool],
              config: ExtractConfig) -> List[str]:
    """Return what keeps extract from making sequences of the streams that are there.

    An image encoding or cloud layout extract cannot decode (first message), and a stream
    whose mean period exceeds its ``max_age``: most grid steps would be invalid.
    """
    found = []
    ages = {name: age for name, (_, age) in _streams(config).items()}
    for name, topic in needed.items():
        if not present[name]:
            continue
        t = topics[topic]
        if name == 'FPV image' and 'encoding' in t and \
                t['encoding'] not in bagread.IMAGE_ENCODINGS:
            found.append(f'{name} ({topic}) encoding {t["encoding"]!r} is not one extract '
                         f'decodes ({", ".join(bagread.IMAGE_ENCODINGS)})')
        if name == 'lidar' and 'fields' in t and not {'x', 'y', 'z'} <= set(t['fields']):
            found.append(f'{name} ({topic}) has no x, y, z fields (has '
                         f'{" ".join(t["fields"]) or "none"})')
        if t['rate_hz'] > 0 and 1.0 / t['rate_hz'] > ages[name]:
            found.append(f'{name} ({topic}) at {t["rate_hz"]:.2f} Hz: its period exceeds '
                         f'max_age {ages[name]:g} s, most steps would be invalid')
    return found


def _first(reader, con):
    for _, _, raw in reader.messages(connections=[con]):
        return reader.deserialize(raw, con.msgtype)
    return None


def _details(reader, con) -> Dict:
    """Return the image encoding and size or the cloud fields of a topic's first message."""
    if con.msgtype not in reader.typestore.fielddefs:
        return {'note': 'no type definition'}
    kind = con.msgtype.split('/')[-1]
    if kind not in ('Image', 'PointCloud2'):
        return {}
    msg = _first(reader, con)
    if msg is None:
        return {}
    if kind == 'Image':
        return {'encoding': str(msg.encoding), 'width': int(msg.width),
                'height': int(msg.height)}
    return {'fields': [str(f.name) for f in msg.fields], 'points': int(msg.width * msg.height)}


def inspect_bag(path, config: ExtractConfig) -> Dict:
    """Return the inspection of one bag (a JSON-able dict); raise BagError if unreadable."""
    reader = bagread.open_bag(path)
    try:
        topics: Dict[str, Dict] = {}
        times: Dict[str, list] = {}
        for con in reader.connections:
            entry = topics.setdefault(con.topic, {'type': con.msgtype})
            entry.update(_details(reader, con) if 'type' in entry and len(entry) == 1 else {})
            times.setdefault(con.topic, [])
        try:
            for con, t, _ in reader.messages():
                times[con.topic].append(t)
        except Exception as exc:
            raise bagread.BagError(f'{path}: corrupt or truncated data: '
                                   f'{bagread.one_line(exc)}') from None
        start = min((min(v) for v in times.values() if v), default=0)
        end = max((max(v) for v in times.values() if v), default=0)
        for topic, stamps in times.items():
            t = np.sort(np.asarray(stamps, np.int64)) * NS
            span = float(t[-1] - t[0]) if len(t) > 1 else 0.0
            topics[topic].update({'count': int(len(t)),
                                  'rate_hz': (len(t) - 1) / span if span > 0 else 0.0,
                                  'max_gap_s': float(np.diff(t).max()) if len(t) > 1 else 0.0})
        odometry = _odometry(reader, config.odometry.topic)
    finally:
        reader.close()
    needed = {name: topic for name, (topic, _) in _streams(config).items()}
    present = {name: topic in topics and topics[topic]['count'] > 0
               for name, topic in needed.items()}
    given = sim_conventions(sim_metadata(path) if config.use_sim_metadata else None)
    detection = None
    if odometry is not None:
        stamps, values = odometry
        detection = conv.detect(stamps * NS, values[:, :3], values[:, 3:7], values[:, 7:10])
    resolved, why = conv.resolve(config.conventions, detection, given)
    conventions = _conventions(resolved, why, detection, given)
    return {'bag': str(path), 'format': bagread.bag_format(path),
            'duration_s': (end - start) * NS, 'topics': topics,
            'extract_needs': {name: {'topic': needed[name], 'present': ok}
                              for name, ok in present.items()},
            'conventions': conventions,
            'verdict': _verdict(present, needed, resolved, why,
                                _problems(topics, needed, present, config)
                                + ([conventions['contradicted']]
                                   if conventions['contradicted'] else []))}


def _odometry(reader, topic: str):
    cons = [c for c in reader.connections if c.topic == topic
            and c.msgtype in reader.typestore.fielddefs]
    if not cons:
        return None
    stamps, values = [], []
    for _, t, msg in bagread.messages(reader, cons):
        try:
            values.append(bagread.odometry(msg))
        except (AttributeError, TypeError, ValueError):
            continue
        stamps.append(bagread.stamp_ns(msg, t))
    if len(stamps) < 3:
        return None
    from piaug_nav.core.data.grid import sort_stream
    return sort_stream(np.array(stamps, np.int64), np.array(values, np.float64))


def _conventions(resolved, why, detection, given) -> Dict:
    out = {'twist_frame': resolved.twist_frame if resolved else None,
           'heading_offset': resolved.heading_offset if resolved else None,
           'source': resolved.source if resolved else None, 'undecided': why,
           'simulator_metadata': given or None}
    out['contradicted'] = (conv.contradiction(resolved, detection, "the bag's odometry")
                           if resolved is not None and detection is not None
                           and resolved.source != 'detected' else '')
    out['reversing'] = (detection.heading.reverse_warning() if detection is not None
                        and resolved is not None and 'detected' in resolved.source
                        and given.get('heading_offset') is None else '')
    if detection is not None:
        tw, hd = detection.twist, detection.heading
        out['detection'] = {
            'twist_frame': tw.frame, 'residual_child': tw.residual_child,
            'residual_world': tw.residual_world, 'moving_samples': tw.samples,
            'twist_reason': tw.reason, 'heading_offset': hd.offset,
            'travel_minus_yaw': hd.mean, 'heading_residual': hd.residual,
            'heading_spread': hd.spread, 'heading_reason': hd.reason}
    return out


def _verdict(present, needed, resolved, why, problems: List[str]) -> str:
    """Return READY or NOT READY with every reason found, joined by '; '."""
    reasons = []
    missing = [f'{name} ({needed[name]})' for name, ok in present.items() if not ok]
    if missing:
        reasons.append(f'no {", ".join(missing)}')
    if resolved is None:
        reasons.append(f'{why}; set conventions.twist_frame / conventions.heading_offset')
    reasons += problems
    if reasons:
        return 'NOT READY for extract: ' + '; '.join(reasons)
    return (f'READY for extract: twist frame {resolved.twist_frame}, heading offset '
            f'{resolved.heading_offset:+.4f} rad ({resolved.source})')


def _f(v, digits=3) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return '-'
    return f'{v:.{digits}f}' if isinstance(v, float) else str(v)


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and bool(np.isfinite(v))


def markdown(report: Dict) -> str:
    """Return the Markdown of one bag's inspection."""
    r = report
    out = [f'# {r["bag"]}', '', f'{r["format"]}, {r["duration_s"]:.1f} s.', '',
           '| topic | type | count | rate (Hz) | max gap (s) | details |',
           '|---|---|---|---|---|---|']
    for topic, t in sorted(r['topics'].items()):
        details = []
        if 'encoding' in t:
            details.append(f'{t["encoding"]} {t["width"]}x{t["height"]}')
        if 'fields' in t:
            details.append(f'fields {" ".join(t["fields"])} ({t["points"]} points)')
        if 'note' in t:
            details.append(t['note'])
        out.append(f'| `{topic}` | {t["type"]} | {t["count"]} | {t["rate_hz"]:.1f} | '
                   f'{t["max_gap_s"]:.3f} | {"; ".join(details)} |')
    out += ['', '## Streams extract needs', '']
    out += [f'- {name}: `{n["topic"]}` {"present" if n["present"] else "MISSING"}'
            for name, n in r['extract_needs'].items()]
    c = r['conventions']
    out += ['', '## Conventions', '']
    d = c.get('detection')
    if d:
        why_t = f': {d["twist_reason"]}' if d['twist_reason'] else ''
        why_h = f': {d["heading_reason"]}' if d['heading_reason'] else ''
        offset = f"{_f(d['heading_offset'], 4)} rad" if d['heading_offset'] is not None \
            else 'undecidable'
        measured = _finite(d['travel_minus_yaw'])  # not measured without moving samples
        twist = (f' (RMS residual child {_f(d["residual_child"])} m/s, world '
                 f'{_f(d["residual_world"])} m/s, ' if _finite(d['residual_child']) else ' (')
        heading = (f' (travel - yaw {_f(d["travel_minus_yaw"], 4)} rad, residual '
                   f'{_f(d["heading_residual"], 4)} rad, spread {_f(d["heading_spread"])} '
                   f'rad)' if measured else '')
        out += [f'- twist frame detected: {d["twist_frame"] or "undecidable"}{twist}'
                f'{d["moving_samples"]} moving samples){why_t}',
                f'- heading offset detected: {offset}{heading}{why_h}']
    else:
        out.append('- no odometry to detect from')
    if c['simulator_metadata']:
        out.append(f'- simulator metadata: {c["simulator_metadata"]}')
    if c.get('contradicted'):
        out.append(f'- WARNING: {c["contradicted"]}')
    if c.get('reversing'):
        out.append(f'- WARNING: {c["reversing"]}')
    out += ['', f'**Verdict:** {r["verdict"]}', '']
    return '\n'.join(out)
