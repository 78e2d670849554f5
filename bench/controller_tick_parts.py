#!/usr/bin/env python3
"""
What each part of the real-time controller's tick costs, timed without a profiler.

One process builds the package's ``ControllerNode`` on config/real_arm.yaml (its topics
remapped to private names: nothing matches them) and times, on this thread's CPU clock
(``time.thread_time_ns``: preemption by other work on the machine is not counted), the
pieces that ``on_joint_state`` runs per tick, then the whole callback with a message
already taken, then alternatives the plan for issue 15 considers (a raw CDR decode of
the JointState, a raw publish of pre-encoded bytes, one clock read). Each figure is
the best of ``--repeats`` loops of ``--number`` calls [us per call]. What it does not
time: the take from DDS and the executor (bench_controller_tick.py's profile and /proc
figures), and a publish to a matched reader (here nobody is subscribed).

Usage::

    .venv/bin/python bench/controller_tick_parts.py [--number 2000] [--repeats 5]
        [--json bench/results/controller_tick_parts.json]
"""

import argparse
import array
import gc
import json
import math
from pathlib import Path
import struct
import sys
import time

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT))

from bench_pingpong import bench_environment, machine  # noqa: E402

REAL_ARM = ROOT / 'config' / 'real_arm.yaml'
PRIVATE = '/tick_parts'


def best_us(func, number: int, repeats: int) -> float:
    """Return the best per-call CPU time of ``func()`` over ``repeats`` loops [us]."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.thread_time_ns()
        for _ in range(number):
            func()
        best = min(best, (time.thread_time_ns() - t0) / number)
    return best / 1e3


# --- a raw CDR decoder of sensor_msgs/JointState (the alternative to rclpy's) --------
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')


def _string_end(buf, at):
    """Return the offset after the CDR string at ``at`` (length, bytes, NUL)."""
    (n,) = _U32.unpack_from(buf, at)
    return at + 4 + n


def _doubles(buf, at):
    """Return (tuple of float64, next offset) of the CDR sequence at ``at``."""
    at = (at + 3) & ~3
    (n,) = _U32.unpack_from(buf, at)
    at += 4
    if n:
        at = 4 + ((at - 4 + 7) & ~7)  # doubles align to 8 from the end of the 4-byte header
    return struct.unpack_from(f'<{n}d', buf, at), at + 8 * n


def decode_joint_state(buf, names_cache: dict):
    """
    Decode a serialised JointState: (sec, nanosec, names, position, velocity, effort).

    Little-endian XCDR1 as Fast DDS writes it. The names are cached by their encoded
    bytes (a driver sends the same names every message): one dict lookup, no decode.
    """
    sec, nanosec = _STAMP.unpack_from(buf, 4)
    at = _string_end(buf, 12)  # frame_id
    at = (at + 3) & ~3
    start = at
    (count,) = _U32.unpack_from(buf, at)
    at += 4
    for _ in range(count):
        at = (at + 3) & ~3
        at = _string_end(buf, at)
    key = bytes(buf[start:at])
    names = names_cache.get(key)
    if names is None:
        names = names_cache[key] = _decode_names(buf, start, count)
    position, at = _doubles(buf, at)
    velocity, at = _doubles(buf, at)
    effort, at = _doubles(buf, at)
    return sec, nanosec, names, position, velocity, effort


def _decode_names(buf, at, count):
    at += 4
    out = []
    for _ in range(count):
        at = (at + 3) & ~3
        (n,) = _U32.unpack_from(buf, at)
        out.append(bytes(buf[at + 4:at + 3 + n]).decode())
        at += 4 + n
    return tuple(out)


def command_bytes_template(msg) -> tuple:
    """Return (serialised command as a bytearray, offset of its data doubles)."""
    from rclpy.serialization import serialize_message
    data = bytearray(serialize_message(msg))
    return data, len(data) - 8 * len(msg.data)


def build_node():
    """Init rclpy with config/real_arm.yaml and return a ControllerNode on private topics."""
    import rclpy
    from twolink_ros.ros.controller_node import ControllerNode
    rclpy.init(args=['controller_tick_parts', '--ros-args', '--params-file', str(REAL_ARM),
                     '-r', f'joint_states:={PRIVATE}/joint_states',
                     '-r', f'reference:={PRIVATE}/reference',
                     '-r', f'/controller/commands:={PRIVATE}/commands',
                     '-r', f'~/state:={PRIVATE}/state', '--log-level', 'error'])
    return ControllerNode()


def reference_message(joints, stamp_ns: int):
    """Return a one-point JointTrajectory at ``stamp_ns`` (the trajectory node's shape)."""
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    from twolink_ros.ros import conversions as conv
    msg = JointTrajectory(joint_names=list(joints))
    msg.header.stamp = conv.to_time(stamp_ns)
    msg.points = [JointTrajectoryPoint(positions=[0.0, 0.0], velocities=[0.5, 0.5],
                                       accelerations=[0.0, 0.0])]
    return msg


def measure(number: int, repeats: int) -> dict:
    """Time every part; return {name: us per call} in the tick's order."""
    import numpy as np
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState
    from twolink_ros.core.controllers import make_controller
    from twolink_ros.core.references import ReferenceSample
    from twolink_ros.core.safety import check_magnitude
    from twolink_ros.names import STATE_FIELDS
    from twolink_ros.ros import conversions as conv

    node = build_node()
    joints = node.joints
    state = conv.joint_state(time.time_ns(), joints, [0.1, 0.2], [0.3, 0.4], [0.0, 0.0])
    raw = serialize_message(state)
    decoded = decode_joint_state(raw, {})
    expected = (state.header.stamp.sec, state.header.stamp.nanosec, tuple(state.name),
                tuple(state.position), tuple(state.velocity), tuple(state.effort))
    if decoded != expected:
        raise RuntimeError(f'raw decoder: {decoded} != {expected}')
    q, v = np.array([0.1, 0.2]), np.array([0.3, 0.4])
    ref = ReferenceSample(np.array([0.1, 0.2]), np.array([0.3, 0.4]), np.zeros(2))
    # The reference as the trajectory node sends it: acquired after 5 messages in a row.
    for _ in range(node.safety.reacquire_samples):
        node.on_reference(reference_message(joints, time.time_ns()))
    clock = node.get_clock()
    law = make_controller(node.config)  # its own time line, apart from the node's
    t = [0.0]

    def update():
        t[0] += 1e-3
        return law.update(t[0], q, v, ref)

    out = update()

    def stamped():
        state.header.stamp.sec, state.header.stamp.nanosec = divmod(time.time_ns(), 10**9)
        return state

    def tick():
        node.watchdog.reference_rx = time.monotonic()  # keep the reference fresh
        node.on_joint_state(stamped())

    for _ in range(500):  # past the start-up ramp of the command
        tick()
    cmd = node._command_msg
    template, offset = command_bytes_template(cmd)
    pack = struct.Struct('<2d').pack_into
    names_cache = {}
    parts = {
        'deserialise JointState (rclpy: message objects)':
            lambda: deserialize_message(raw, JointState),
        'raw CDR decode of the same bytes (struct, names cached)':
            lambda: decode_joint_state(raw, names_cache),
        'read_joint_state': lambda: conv.read_joint_state(state, joints),
        'check_magnitude x 2': lambda: (check_magnitude('p', q), check_magnitude('v', v)),
        'from_time(header.stamp)': lambda: conv.from_time(state.header.stamp),
        'get_clock().now().nanoseconds': lambda: clock.now().nanoseconds,
        'time.time_ns()': time.time_ns,
        'time.monotonic()': time.monotonic,
        '_check_realtime_stamp (one clock read)':
            lambda: (setattr(node, 'last_state_stamp', None),
                     node._check_realtime_stamp(time.time_ns())),
        'reference lookup (_reference_fresh + window.at)':
            lambda: (node._reference_fresh(), node.latest_reference.at(time.time_ns())),
        'Controller.update (the law)': update,
        'finite check of tau, s, phi_hat (tolist, isfinite)':
            lambda: all(map(math.isfinite, (*out.tau.tolist(), *out.s.tolist(),
                                            *out.phi_hat.tolist()))),
        'ramp.limit (inactive) + tolist': lambda: node.ramp.limit(out.tau.tolist()),
        'saturated.any() + np.maximum of |e1|':
            lambda: (out.saturated.any(), np.maximum(node._window['max_e1'], np.abs(out.e1))),
        'publish Float64MultiArray (no reader)':
            lambda: (setattr(cmd, 'data', array.array('d', out.tau.tolist())),
                     node.pub_command.publish(cmd)),
        'publish pre-encoded bytes (raw, no reader)':
            lambda: (pack(template, offset, *out.tau.tolist()),
                     node.pub_command.publish(bytes(template))),
        'build a JointState command (command_format joint_state)':
            lambda: conv.joint_state(0, joints, effort=out.tau.tolist()),
        '~/state: get_subscription_count': node.pub_state.get_subscription_count,
        '~/state: fill + publish (no reader)':
            lambda: node.pub_state.publish(conv.fill_controller_state(
                node._state_msg, 0, **{f: getattr(out, f) for f in STATE_FIELDS})),
        'whole on_joint_state, message already taken': tick,
    }
    results = {}
    for name, func in parts.items():
        results[name] = best_us(func, number, repeats)
    gc.collect()
    before = sum(s['collections'] for s in gc.get_stats())
    for _ in range(number):
        tick()
    after = sum(s['collections'] for s in gc.get_stats())
    results['gc collections per 1000 ticks'] = (after - before) * 1000.0 / number
    for name, saving in ablations(node, state, out, tick, number, repeats).items():
        results[f'in the callback, by ablation: {name}'] = saving
    node.destroy_node()
    return results


def raw_publisher(publisher):
    """Return publish(msg) that sends ``msg.data`` as pre-encoded Float64MultiArray bytes."""
    from twolink_ros.ros import conversions as conv
    template, offset = command_bytes_template(conv.command([0.0, 0.0], ('a', 'b')))
    pack = struct.Struct('<2d').pack_into
    send = publisher.publish

    def publish(msg):
        pack(template, offset, *msg.data)
        send(bytes(template))
    return publish


def stamp_check_on_time_ns(node):
    """Return ``node._check_realtime_stamp`` with the clock read by time.time_ns()."""
    from twolink_ros.core.errors import InputError
    from twolink_ros.decode import NS

    def check(stamp):
        if node.last_state_stamp is not None and stamp <= node.last_state_stamp:
            raise InputError('not after the last one')
        ahead = stamp - time.time_ns()
        if ahead > node.safety.max_future_stamp * NS or -ahead > node.safety.max_stamp_age * NS:
            raise InputError('stamp out of bounds')
    return check


def ablations(node, state, out, tick, number: int, repeats: int) -> dict:
    """
    Return what each part costs inside the whole callback [us]: with minus without it.

    A tight loop of one part runs with hot caches; inside the callback the same code
    costs more. Each part is replaced in turn by a stand-in that does no work (the
    law's output precomputed, a publish that sends nothing, ...) and the callback is
    timed again, alternating with the whole callback; the stand-ins' own call costs
    (well under 0.1 us) are not subtracted. Differences below ~2 us are noise here.
    """
    from twolink_ros.ros import controller_node
    from twolink_ros.ros import conversions as conv
    js = conv.read_joint_state(state, node.joints)
    stand_ins = {
        'Controller.update (the law)': (node.controller, 'update', lambda *a: out),
        'command publish (rclpy, Float64MultiArray)': (node.pub_command, 'publish',
                                                       lambda msg: None),
        'read_joint_state': (conv, 'read_joint_state', lambda msg, joints: js),
        'check_magnitude x 2': (controller_node, 'check_magnitude', lambda *a: None),
        '_check_realtime_stamp (get_clock().now())': (node, '_check_realtime_stamp',
                                                      lambda stamp: None),
        '~/state get_subscription_count': (node.pub_state, 'get_subscription_count',
                                           lambda: 0),
        # Alternatives: what they save against the code as it is.
        'saving of a raw publish (pre-encoded bytes)': (node.pub_command, 'publish',
                                                        raw_publisher(node.pub_command)),
        'saving of time.time_ns() for get_clock().now() in the stamp check':
            (node, '_check_realtime_stamp', stamp_check_on_time_ns(node)),
    }
    out_us = {}
    for name, (owner, attr, stand_in) in stand_ins.items():
        module = owner is conv or owner is controller_node
        original = getattr(owner, attr)
        with_part, without = math.inf, math.inf
        for _ in range(repeats):  # alternated, so that a change of load hits both
            with_part = min(with_part, best_us(tick, number, 1))
            setattr(owner, attr, stand_in)
            try:
                without = min(without, best_us(tick, number, 1))
            finally:
                if module:
                    setattr(owner, attr, original)
                else:
                    delattr(owner, attr)  # the class's method again
        out_us[name] = with_part - without
    return out_us


def main() -> int:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    p.add_argument('--number', type=int, default=2000, help='calls per loop')
    p.add_argument('--repeats', type=int, default=5, help='loops; the best is kept')
    p.add_argument('--json', help='write the figures here')
    args = p.parse_args()
    import os
    env = bench_environment()
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    import rclpy
    try:
        results = measure(args.number, args.repeats)
    finally:
        rclpy.try_shutdown()
    print(f'per call, best of {args.repeats} x {args.number} [us, thread CPU]; '
          f'{machine()}')
    for name, us in results.items():
        print(f'  {us:8.2f}  {name}')
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({
            'command': ' '.join(['.venv/bin/python', *sys.argv]), 'machine': machine(),
            'us_per_call': results}, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
