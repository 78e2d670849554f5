"""
Message fields -> arrays by joint name, and integer-nanosecond stamps, without rclpy.

The nodes (``twolink_ros.ros.conversions`` re-exports these) and the bag tools
(``twolink_ros.analysis.bag_series``, which must run without ROS) decode with the same
functions: they read fields only (``msg.name``, ``msg.header.stamp.sec``), so an rclpy
message and a rosbags dataclass of the same type are read alike. Every reader raises
``InputError`` naming the problem (missing or duplicate joint, wrong length, non-finite
value).
"""

import math
from typing import Dict, List, Sequence, Tuple

import numpy as np

from twolink_ros.core.errors import InputError
from twolink_ros.core.windows import NS  # stamps are integer ns everywhere


def split_ns(stamp_ns: int) -> Tuple[int, int]:
    """Return (sec, nanosec) of integer nanoseconds, as builtin_interfaces/Time holds them."""
    return divmod(int(stamp_ns), NS)


def seconds(stamp_ns):
    """Seconds (float, or a float array) of integer nanoseconds."""
    return stamp_ns * 1e-9


def from_time(stamp) -> int:
    """Integer nanoseconds from a builtin_interfaces Time or Duration (sec, nanosec)."""
    return int(stamp.sec) * NS + int(stamp.nanosec)


# Joint index lists by (names, joints): a reader sees the same name list every message.
_INDEX_CACHE: Dict[tuple, list] = {}


def _index(names: Sequence[str], joints: Sequence[str], what: str) -> list:
    key = (tuple(names), tuple(joints))
    found = _INDEX_CACHE.get(key)
    if found is not None:
        return found
    if len(_INDEX_CACHE) > 64:
        _INDEX_CACHE.clear()
    index = _INDEX_CACHE[key] = _index_of(list(names), joints, what)
    return index


def _index_of(names: list, joints: Sequence[str], what: str) -> list:
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise InputError(f'{what}: duplicate joint names {dup}')
    missing = [j for j in joints if j not in names]
    if missing:
        raise InputError(f'{what}: missing joints {missing} (has {names})')
    return [names.index(j) for j in joints]


def _pick(values: Sequence[float], index: list, size: int, what: str) -> List[float]:
    if len(values) != size:
        raise InputError(f'{what}: {len(values)} values for {size} names')
    out = [float(values[i]) for i in index]
    if not all(map(math.isfinite, out)):
        raise InputError(f'{what}: non-finite value {out}')
    return out


def joint_state_floats(msg, joints: Sequence[str],
                       fields: Tuple[str, ...] = ('position', 'velocity'),
                       what: str = 'joint_states') -> Tuple[List[float], ...]:
    """Read the requested fields of ``msg`` in the order of ``joints``, as lists of floats."""
    index = _index(msg.name, joints, what)
    n = len(msg.name)
    return tuple([_pick(getattr(msg, f), index, n, f'{what}.{f}') for f in fields])


def read_joint_state(msg, joints: Sequence[str],
                     fields: Tuple[str, ...] = ('position', 'velocity'),
                     what: str = 'joint_states') -> Dict[str, np.ndarray]:
    """Read the requested fields of ``msg`` in the order of ``joints``; extra joints ignored."""
    return dict(zip(fields, map(np.array, joint_state_floats(msg, joints, fields, what))))


def read_trajectory(msg, joints: Sequence[str],
                    fields: Tuple[str, ...] = ('positions', 'velocities', 'accelerations'),
                    what: str = 'reference') -> Tuple[List[int], Dict[str, np.ndarray]]:
    """
    Read a JointTrajectory as samples: (stamps [ns], {field: (points, joints) array}).

    Point i is valid at header stamp + its time_from_start, which must not be negative
    and must increase. The first field is required in every point; the others may be
    empty in a point (read as 0, e.g. a reference without accelerations). Every value is
    checked finite; extra joints are ignored.
    """
    points = msg.points
    if not len(points):
        raise InputError(f'{what}: trajectory has no points')
    index = _index(msg.joint_names, joints, what)
    n = len(msg.joint_names)
    header = from_time(msg.header.stamp)
    stamps = [header + from_time(p.time_from_start) for p in points]
    if stamps[0] < header or any(b <= a for a, b in zip(stamps, stamps[1:])):
        raise InputError(f'{what}: time_from_start must be >= 0 and increase')
    zeros = [0.0] * len(joints)
    out = {}
    for k, field in enumerate(fields):
        rows = []
        for i, p in enumerate(points):
            values = getattr(p, field)
            if k and not len(values):
                rows.append(zeros)
                continue
            if len(values) != n:
                raise InputError(f'{what}.{field}: point {i} has {len(values)} values for '
                                 f'{n} names')
            row = [float(values[j]) for j in index]
            if not all(map(math.isfinite, row)):
                raise InputError(f'{what}.{field}: non-finite value {row} (point {i})')
            rows.append(row)
        out[field] = np.array(rows)
    return stamps, out


def read_tip_force(msg, what: str = 'tip wrench', axes: int = 2) -> np.ndarray:
    """Tip force [N] of a WrenchStamped, checked finite: planar (x, y), or (x, y, z)."""
    f = msg.wrench.force
    force = np.array([float(f.x), float(f.y), float(f.z)][:axes])
    if not np.all(np.isfinite(force)):
        raise InputError(f'{what}: non-finite force {force.tolist()}')
    return force


def read_command(msg, size: int) -> np.ndarray:
    """Effort values of a Float64MultiArray command, in the receiver's joint order."""
    data = [float(x) for x in msg.data]
    if len(data) != size:
        raise InputError(f'command: expected {size} values, got {len(data)}')
    if not all(map(math.isfinite, data)):
        raise InputError(f'command: non-finite value {data}')
    return np.array(data)
