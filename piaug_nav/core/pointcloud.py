"""The one PointCloud2 decoder: named fields of a cloud as numpy views, with ROS's layout rules.

Duck-typed over the message (``fields`` with name/offset/datatype, width, height, point_step,
row_step, is_bigendian, data), so the nodes' rclpy messages (``piaug_nav.ros.msgs``) and the
bags' rosbags messages (``piaug_nav.core.data.bagread``, for ``piaug extract``) are read by
the same code. The datatype numbers are sensor_msgs/PointField's (INT8 = 1 ... FLOAT64 = 8).
Every malformed cloud raises :class:`InvalidInput` (a ``ValueError``) with a short reason.
"""

from typing import Dict, Optional, Sequence

import numpy as np

from piaug_nav.core import validation
from piaug_nav.core.validation import InputLimits, InvalidInput

# sensor_msgs/PointField datatype -> numpy scalar type
POINT_DTYPES = {1: np.int8, 2: np.uint8, 3: np.int16, 4: np.uint16, 5: np.int32, 6: np.uint32,
                7: np.float32, 8: np.float64}


# Fields that hold metres or seconds: a cloud that declares them as integers is malformed.
FLOAT_FIELDS = ('x', 'y', 'z', 'time')


def cloud_columns(msg, fields: Sequence[str], optional: Sequence[str] = (),
                  limits: Optional[InputLimits] = None) -> Dict[str, np.ndarray]:
    """Return {field: (N,) view} for ``fields`` (all required) and those of ``optional`` present.

    Raises InvalidInput for more than ``limits.max_points`` points (before anything is read;
    no limit without ``limits``), a field named twice, a missing field, an unknown datatype,
    x/y/z/time not floats, a field outside the point, fields that share bytes, a data buffer
    shorter than the points need, or rows that overlap. (A wrong ``is_bigendian`` flag on
    float data cannot be told from the bytes.) An organised
    cloud with padded rows (row_step > width x point_step) is read row by row.
    """
    by_name = {f.name: f for f in msg.fields}
    if len(by_name) < len(msg.fields):
        names = [f.name for f in msg.fields]
        raise InvalidInput('point cloud field given twice',
                           f'PointCloud2 fields {sorted({m for m in names if names.count(m) > 1})}'
                           ' appear more than once')
    width, height = int(msg.width), int(msg.height)
    step, row_step = int(msg.point_step), int(msg.row_step)
    n = width * height
    if limits is not None:
        validation.point_count(width, height, limits)
    # an unorganised cloud (height 1) is read as width back-to-back points: its row_step is
    # not used, so a wrong one (an empty cloud with row_step 1) is no reason to drop it
    if len(msg.data) < n * step or (height > 1 and row_step * height > len(msg.data)):
        raise InvalidInput('point cloud data too small',
                           f'PointCloud2 of {n} points x {step} B has only '
                           f'{len(msg.data)} data bytes')
    spec = {}
    for name in list(fields) + [k for k in optional if k in by_name and k not in fields]:
        field = by_name.get(name)
        if field is None:
            raise InvalidInput('point cloud field missing',
                               f'PointCloud2 has no field {name!r} (has {sorted(by_name)})')
        if int(field.datatype) not in POINT_DTYPES:
            raise InvalidInput('point cloud field of unknown datatype',
                               f'PointCloud2 field {name!r} has unknown datatype '
                               f'{field.datatype}')
        dtype = np.dtype(POINT_DTYPES[int(field.datatype)])
        if int(field.offset) + dtype.itemsize > step:
            raise InvalidInput('point cloud field outside the point',
                               f'PointCloud2 field {name!r} at offset {field.offset} does not '
                               f'fit point_step {step}')
        if name in FLOAT_FIELDS and dtype.kind != 'f':
            raise InvalidInput('point cloud coordinate not a float',
                               f'PointCloud2 field {name!r} has datatype {dtype.name}')
        spec[name] = (dtype.newbyteorder('>' if msg.is_bigendian else '<'), int(field.offset))
    spans = sorted((o, o + d.itemsize, name) for name, (d, o) in spec.items())
    for (_, end, first), (start, _, second) in zip(spans, spans[1:]):
        if start < end:
            raise InvalidInput('point cloud fields overlap',
                               f'PointCloud2 fields {first!r} and {second!r} share bytes')
    if n == 0:
        return {name: np.zeros(0, dtype) for name, (dtype, _) in spec.items()}
    point = np.dtype({'names': list(spec), 'formats': [d for d, _ in spec.values()],
                      'offsets': [o for _, o in spec.values()], 'itemsize': step})
    row = width * step
    if height <= 1 or row_step == row:  # rows back to back: one strided view
        points = np.frombuffer(msg.data, point, count=n)
        return {name: points[name] for name in spec}
    if row_step < row:
        raise InvalidInput('point cloud row_step too small',
                           f'PointCloud2 row_step {row_step} < width {width} x '
                           f'point_step {step}')
    # an organised cloud whose rows are padded (row_step > width x point_step): each row
    # starts row_step bytes after the last, the padding is not points
    grid = np.ndarray((height, width), point, buffer=memoryview(msg.data),
                      strides=(row_step, step))
    return {name: grid[name].reshape(-1) for name in spec}
