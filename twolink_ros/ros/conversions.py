"""
Message <-> core conversions, matched by joint name, validated at the boundary.

Every reader raises ``InputError`` naming the problem (missing or duplicate joint,
wrong length, non-finite value); callers log it and keep their safe output.
"""

import math
from typing import Dict, Sequence, Tuple

from builtin_interfaces.msg import Time
import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from twolink_ros.core.errors import InputError
from twolink_ros.core.references import ReferenceSample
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


def reference(stamp_ns: int, joints: Sequence[str], ref: ReferenceSample) -> JointTrajectory:
    """trajectory_msgs/JointTrajectory with one point valid at its header stamp."""
    msg = JointTrajectory()
    msg.header.stamp = to_time(stamp_ns)
    msg.joint_names = list(joints)
    point = JointTrajectoryPoint()
    point.positions = [float(x) for x in ref.q]
    point.velocities = [float(x) for x in ref.v]
    point.accelerations = [float(x) for x in ref.a]
    msg.points = [point]
    return msg


def read_reference(msg: JointTrajectory, joints: Sequence[str]) -> ReferenceSample:
    """Read the first point of ``msg`` as a ReferenceSample; velocity/acceleration default 0."""
    if not msg.points:
        raise InputError('reference: trajectory has no points')
    index = _index(msg.joint_names, joints, 'reference')
    point, n = msg.points[0], len(msg.joint_names)
    q = _pick(point.positions, index, n, 'reference.positions')
    v = (_pick(point.velocities, index, n, 'reference.velocities')
         if len(point.velocities) else np.zeros(len(joints)))
    a = (_pick(point.accelerations, index, n, 'reference.accelerations')
         if len(point.accelerations) else np.zeros(len(joints)))
    return ReferenceSample(q, v, a)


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
