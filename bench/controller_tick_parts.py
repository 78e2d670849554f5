#!/usr/bin/env python3
"""
What each part of the real-time controller's tick costs, timed without a profiler.

One process builds the package's ``ControllerNode`` on config/real_arm.yaml (its topics
remapped to private names: nothing matches them) and times, on this thread's CPU clock
(``time.thread_time_ns``: preemption by other work on the machine is not counted), the
pieces that ``on_joint_state`` runs per tick (next to what they replaced: rclpy's
deserialisation and message publish, ``get_clock().now()``), then the whole callback with
the serialised joint state already taken, then each part's share inside the callback by
ablation. Each figure is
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
import math
from pathlib import Path
import struct
import sys
import time

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT))

from bench_pingpong import bench_environment, machine, write_json  # noqa: E402
from twolink_ros.formats import cdr  # noqa: E402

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
    from twolink_ros.core.topics import STATE_FIELDS
    from twolink_ros.ros import conversions as conv

    node = build_node()
    joints = node.joints
    state = conv.joint_state(time.time_ns(), joints, [0.1, 0.2], [0.3, 0.4], [0.0, 0.0])
    raw = serialize_message(state)
    fields = cdr.decode_joint_state(raw, {})
    q, v = np.array([0.1, 0.2]), np.array([0.3, 0.4])
    ref = ReferenceSample(np.array([0.1, 0.2]), np.array([0.3, 0.4]), np.zeros(2))
    # The reference as the trajectory node sends it: acquired after 5 messages in a row.
    guard = node.guard  # the node's safety decisions (core.command_guard)
    for _ in range(guard.safety.reacquire_samples):
        node.on_reference(reference_message(joints, time.time_ns()))
    clock = node.get_clock()
    law = make_controller(node.config)  # its own time line, apart from the node's
    t = [0.0]

    def update():
        t[0] += 1e-3
        return law.update(t[0], q, v, ref)

    out = update()

    def step():
        t[0] += 1e-3
        return law.step(t[0], [0.1, 0.2], [0.3, 0.4], [0.1, 0.2, 0.3, 0.4, 0.0, 0.0])

    buffer = bytearray(raw)
    stamp_into = struct.Struct('<iI').pack_into

    def stamped():
        stamp_into(buffer, 4, *divmod(time.time_ns(), 10**9))  # header.stamp, after the CDR header
        return bytes(buffer)

    def tick():
        guard.watchdog.reference_rx = time.monotonic()  # keep the reference fresh
        node.on_joint_state(stamped())

    for _ in range(500):  # past the start-up ramp of the command
        tick()
    cmd = conv.command([0.0, 0.0], joints)
    names_cache = {}
    parts = {
        'deserialise JointState (rclpy: message objects)':
            lambda: deserialize_message(raw, JointState),
        'cdr.decode_joint_state of the same bytes (struct, names cached)':
            lambda: cdr.decode_joint_state(raw, names_cache),
        'read_joint_state (arrays, as before)': lambda: conv.read_joint_state(fields, joints),
        'joint_state_floats (of the decoded fields)':
            lambda: conv.joint_state_floats(fields, joints),
        'check_magnitude x 2': lambda: (check_magnitude('p', q), check_magnitude('v', v)),
        'from_time(header.stamp)': lambda: conv.from_time(state.header.stamp),
        'get_clock().now().nanoseconds': lambda: clock.now().nanoseconds,
        'time.time_ns()': time.time_ns,
        'time.monotonic()': time.monotonic,
        "the node's _now_ns() (sim time off)": node._now_ns,
        'guard.check_state (check_magnitude x 2, stamp checks)':
            lambda: (setattr(guard, 'last_state_stamp', None),
                     guard.check_state(time.time_ns(), [0.1, 0.2], [0.3, 0.4],
                                       time.time_ns())),
        'reference lookup (watchdog.reference_fresh + window.at)':
            lambda: (guard.watchdog.reference_fresh(time.monotonic()),
                     guard.reference.at(time.time_ns())),
        'Controller.update (arrays in and out)': update,
        'Controller.step (floats, as the node calls it)': step,
        'finite check of tau, s, phi_hat (tolist, isfinite)':
            lambda: all(map(math.isfinite, (*out.tau.tolist(), *out.s.tolist(),
                                            *out.phi_hat.tolist()))),
        'ramp.limit (inactive) + tolist': lambda: guard.ramp.limit(out.tau.tolist()),
        'saturated.any() + np.maximum of |e1|':
            lambda: (out.saturated.any(), np.maximum(guard._window['max_e1'], np.abs(out.e1))),
        'publish Float64MultiArray as an rclpy message (no reader)':
            lambda: (setattr(cmd, 'data', array.array('d', out.tau.tolist())),
                     node.pub_command.publish(cmd)),
        "publish the node's cdr.Float64ArrayBytes (no reader)":
            lambda: node.pub_command.publish(node._encode_command(0, out.tau.tolist())),
        'build a JointState command (command_format joint_state)':
            lambda: conv.joint_state(0, joints, effort=out.tau.tolist()),
        '~/state: fill + publish (no reader)':
            lambda: node.pub_state.publish(node._state_bytes.encode(
                0, [x for f in STATE_FIELDS for x in getattr(out, f).tolist()], (), ())),
        'whole on_joint_state, bytes already taken': tick,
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
    for name, saving in ablations(node, state, tick, number, repeats).items():
        results[f'in the callback, by ablation: {name}'] = saving
    node.destroy_node()
    return results


def ablations(node, state, tick, number: int, repeats: int) -> dict:
    """
    Return what each part costs inside the whole callback [us]: with minus without it.

    A tight loop of one part runs with hot caches; inside the callback the same code
    costs more. Each part is replaced in turn by a stand-in that does no work (the
    law's output precomputed, a publish that sends nothing, ...) and the callback is
    timed again, alternating with the whole callback; the stand-ins' own call costs
    (well under 0.1 us) are not subtracted. Differences below ~2 us are noise here.
    """
    from rclpy.serialization import serialize_message
    from twolink_ros.core.controllers import make_controller
    from twolink_ros.core import command_guard
    from twolink_ros.ros import conversions as conv
    fields = node._joint_state_fields(serialize_message(state))
    floats = conv.joint_state_floats(fields, node.joints)
    law = make_controller(node.config)
    step_out = law.step(1.0, floats[0], floats[1], [0.0] * 6)
    stand_ins = {
        'Controller.step (the law)': (node.controller, 'step', lambda *a: step_out),
        'command publish (cdr.Float64ArrayBytes)': (node.pub_command, 'publish',
                                                    lambda msg: None),
        'cdr decode (_joint_state_fields)': (  # a fresh stamp, as the bytes carry
            node, '_joint_state_fields', lambda data: fields._replace(stamp_ns=time.time_ns())),
        'joint_state_floats': (conv, 'joint_state_floats', lambda msg, joints: floats),
        'check_magnitude x 2': (command_guard, 'check_magnitude', lambda *a: None),
        'guard.check_state (check_magnitude x 2, stamp checks)': (
            node.guard, 'check_state', lambda stamp, q, v, now_ns: None),
    }
    out_us = {}
    for name, (owner, attr, stand_in) in stand_ins.items():
        module = owner is conv or owner is command_guard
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
        write_json(args.json, {
            'command': ' '.join(['.venv/bin/python', *sys.argv]), 'machine': machine(),
            'us_per_call': results})
    return 0


if __name__ == '__main__':
    sys.exit(main())
