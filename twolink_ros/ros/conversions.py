"""
Message <-> core conversions, matched by joint name, validated at the boundary.

Every reader raises ``InputError`` naming the problem (missing or duplicate joint,
wrong length, non-finite value); callers log it and keep their safe output.
"""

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


def _index(names: Sequence[str], joints: Sequence[str], what: str) -> list:
    names = list(names)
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
    out = np.array([values[i] for i in index], dtype=float)
    if not np.all(np.isfinite(out)):
        raise InputError(f'{what}: non-finite value {out.tolist()}')
    return out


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
    out = {}
    for k, field in enumerate(fields):
        rows = [getattr(p, field) for p in points]
        if k and all(len(r) == 0 for r in rows):
            out[field] = np.zeros((len(points), len(joints)))
            continue
        if any(len(r) != n and (k == 0 or len(r)) for r in rows):
            raise InputError(f'{what}.{field}: a point has the wrong number of values for '
                             f'{n} names')
        values = np.array([r if len(r) else (0.0,) * n for r in rows], dtype=float)[:, index]
        if not np.all(np.isfinite(values)):
            bad = int(np.nonzero(~np.isfinite(values).all(axis=1))[0][0])
            raise InputError(f'{what}.{field}: non-finite value {values[bad].tolist()} '
                             f'(point {bad})')
        out[field] = values
    return stamps, out


def command(tau: Sequence[float], joints: Sequence[str]) -> Float64MultiArray:
    """Effort command in the ros2_control forward/effort controller format."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label='joints', size=len(joints), stride=len(joints))]
    msg.data = [float(x) for x in tau]
    return msg


def read_command(msg: Float64MultiArray, size: int) -> np.ndarray:
    """Effort values of a Float64MultiArray command, in the receiver's joint order."""
    data = np.asarray(msg.data, dtype=float)
    if data.shape != (size,):
        raise InputError(f'command: expected {size} values, got {data.size}')
    if not np.all(np.isfinite(data)):
        raise InputError(f'command: non-finite value {data.tolist()}')
    return data


def controller_state(stamp_ns: int, joints: Sequence[str], **values) -> JointState:
    """Pack the controller internals as a JointState named '<joint>/<quantity>' (plots by name)."""
    names, data = [], []
    for field in STATE_FIELDS:
        for j, joint in enumerate(joints):
            names.append(f'{joint}/{field}')
            data.append(float(values[field][j]))
    return joint_state(stamp_ns, names, position=data)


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
