"""
Message <-> core conversions, matched by joint name, validated at the boundary.

Every reader raises ``InputError`` naming the problem (missing or duplicate joint,
wrong length, non-finite value); callers log it and keep their safe output.
"""

import array
import math
from typing import Dict, List, Sequence, Tuple

from builtin_interfaces.msg import Time
import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import JointTrajectory

from twolink_ros.core.errors import InputError
from twolink_ros.names import STATE_FIELDS


def to_time(stamp_ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    return Time(sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000))


def from_time(stamp: Time) -> int:
    """Integer nanoseconds from builtin_interfaces/Time."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


# Joint index lists by (names, joints): a node sees the same name list every message.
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


def _pick(values: Sequence[float], index: list, size: int, what: str) -> np.ndarray:
    if len(values) != size:
        raise InputError(f'{what}: {len(values)} values for {size} names')
    out = [float(values[i]) for i in index]
    if not all(map(math.isfinite, out)):
        raise InputError(f'{what}: non-finite value {out}')
    return np.array(out)


def joint_state(stamp_ns: int, joints: Sequence[str], position=(), velocity=(),
                effort=()) -> JointState:
    """sensor_msgs/JointState for ``joints``; empty fields stay empty."""
    msg = JointState()
    msg.header.stamp = to_time(stamp_ns)
    msg.name = list(joints)
    msg.position = [float(x) for x in position]
    msg.velocity = [float(x) for x in velocity]
    msg.effort = [float(x) for x in effort]
    return msg


def read_joint_state(msg: JointState, joints: Sequence[str],
                     fields: Tuple[str, ...] = ('position', 'velocity'),
                     what: str = 'joint_states') -> Dict[str, np.ndarray]:
    """Read the requested fields of ``msg`` in the order of ``joints``; extra joints ignored."""
    index = _index(msg.name, joints, what)
    return {f: _pick(getattr(msg, f), index, len(msg.name), f'{what}.{f}') for f in fields}


def read_trajectory(msg: JointTrajectory, joints: Sequence[str],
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
    if not points:
        raise InputError(f'{what}: trajectory has no points')
    index = _index(msg.joint_names, joints, what)
    n = len(msg.joint_names)
    header = from_time(msg.header.stamp)
    stamps = [header + int(p.time_from_start.sec) * 1_000_000_000 +
              int(p.time_from_start.nanosec) for p in points]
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


def command(tau: Sequence[float], joints: Sequence[str]) -> Float64MultiArray:
    """Effort command in the ros2_control forward/effort controller format."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label='joints', size=len(joints), stride=len(joints))]
    msg.data = [float(x) for x in tau]
    return msg


def read_command(msg: Float64MultiArray, size: int) -> np.ndarray:
    """Effort values of a Float64MultiArray command, in the receiver's joint order."""
    data = [float(x) for x in msg.data]
    if len(data) != size:
        raise InputError(f'command: expected {size} values, got {len(data)}')
    if not all(map(math.isfinite, data)):
        raise InputError(f'command: non-finite value {data}')
    return np.array(data)


def controller_state(stamp_ns: int, joints: Sequence[str], **values) -> JointState:
    """Pack the controller internals as a JointState named '<joint>/<quantity>' (plots by name)."""
    msg = JointState(name=[f'{joint}/{field}' for field in STATE_FIELDS for joint in joints])
    return fill_controller_state(msg, stamp_ns, **values)


def fill_controller_state(msg: JointState, stamp_ns: int, **values) -> JointState:
    """Refill a ``controller_state`` message with new values (cheaper than a new one)."""
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.position = array.array('d', [float(x) for field in STATE_FIELDS
                                     for x in values[field]])
    return msg


def read_controller_state(msg: JointState, joints: Sequence[str]) -> Dict[str, np.ndarray]:
    """Inverse of ``controller_state``: {quantity: (n_joints,)}."""
    lookup = dict(zip(msg.name, msg.position))
    try:
        return {f: np.array([lookup[f'{j}/{f}'] for j in joints]) for f in STATE_FIELDS}
    except KeyError as err:
        raise InputError(f'controller state: missing entry {err}') from None


def finite_or_none(x: float):
    """``x`` if finite, else None (for diagnostics values)."""
    return x if math.isfinite(x) else None
