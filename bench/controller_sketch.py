#!/usr/bin/env python3
"""
A sketch of the real-time controller's cheaper tick, to measure what the plan saves.

Not the package's controller: ``SketchControllerNode`` is ``ControllerNode`` with its
joint_states input taken raw (serialised bytes, decoded by
``controller_tick_parts.decode_joint_state``, names matched through the same cached
index as ``decode.read_joint_state``), every check of ``on_joint_state`` kept on floats in
one pass (names, lengths, finite and within ``MAX_INPUT_MAGNITUDE``, stamp order, future
and old stamps), the clock read once per tick with ``time.time_ns()`` (realtime on wall
time only), and the Float64MultiArray command published as pre-encoded bytes. The law,
the ramp, the watchdog, the reference path and ~/state are the node's own.
bench_controller_tick.py runs it as target ``controller_sketch``; the QoS overrides of
the params file do not apply to its raw input (sketch).

Usage (as the bench starts it)::

    .venv/bin/python bench/controller_sketch.py --ros-args --params-file config/real_arm.yaml
"""

from pathlib import Path
import struct
import sys
import time

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from controller_tick_parts import command_bytes_template, decode_joint_state  # noqa: E402
import numpy as np  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from twolink_ros.core.errors import ConfigError, InputError  # noqa: E402
from twolink_ros.core.safety import MAX_INPUT_MAGNITUDE  # noqa: E402
from twolink_ros.decode import _index, NS  # noqa: E402
from twolink_ros.ros import topics  # noqa: E402
from twolink_ros.ros.controller_node import ControllerNode  # noqa: E402
from twolink_ros.ros.node_main import run  # noqa: E402

LITTLE_ENDIAN_CDR = 1  # second byte of the encapsulation header (CDR_LE)


class SketchControllerNode(ControllerNode):
    """ControllerNode with a raw joint_states input and a raw command publish."""

    def __init__(self):
        super().__init__()
        if self.mode != 'realtime' or self.get_parameter('use_sim_time').value:
            raise ConfigError('controller_sketch: realtime on wall time only')
        topic = self.resolve_topic_name(topics.JOINT_STATES)
        for sub in list(self.subscriptions):
            if sub.topic_name == topic:
                self.destroy_subscription(sub)
        self.create_subscription(JointState, topics.JOINT_STATES, self.on_raw_joint_state,
                                 topics.input_qos(self.mode), raw=True)
        self._names = {}
        self._template, self._offset = command_bytes_template(self._command_msg)
        self._pack = struct.Struct(f'<{len(self.joints)}d').pack_into

    def on_raw_joint_state(self, data: bytes):
        """Check the serialised state on floats; compute when the reference is fresh."""
        if self.done:
            return
        try:
            if data[1] != LITTLE_ENDIAN_CDR:
                raise InputError('joint_states: not little-endian CDR (sketch)')
            sec, nanosec, names, position, velocity, _ = decode_joint_state(data,
                                                                            self._names)
            i, j = _index(names, self.joints, 'joint_states')
            n = len(names)
            if len(position) != n or len(velocity) != n:
                raise InputError(f'joint_states: {len(position)} positions, '
                                 f'{len(velocity)} velocities for {n} names')
            q1, q2, v1, v2 = position[i], position[j], velocity[i], velocity[j]
            bound = MAX_INPUT_MAGNITUDE
            if not (-bound <= q1 <= bound and -bound <= q2 <= bound and
                    -bound <= v1 <= bound and -bound <= v2 <= bound):  # NaN fails too
                raise InputError(f'joint_states: value beyond +-{bound:g} or non-finite '
                                 f'{[q1, q2, v1, v2]}')
            stamp = sec * NS + nanosec
            last = self.last_state_stamp
            if last is not None and stamp <= last:
                raise InputError(f'joint_states stamp {stamp} ns is not after the last one '
                                 f'({last} ns)')
            ahead = stamp - time.time_ns()  # the tick's one clock read
            if ahead > self.safety.max_future_stamp * NS:
                raise InputError(f'joint_states stamp is {ahead * 1e-9:.3f} s in the future')
            if -ahead > self.safety.max_stamp_age * NS:
                raise InputError(f'joint_states stamp is {-ahead * 1e-9:.3f} s old')
        except InputError as err:
            self._reject(err)
            return
        q, v = np.array((q1, q2)), np.array((v1, v2))
        self.last_state, self.last_state_stamp = (q, v), stamp
        now = time.monotonic()
        self.watchdog.state_in(now)
        if self.watchdog.reference_fresh(now):
            self._compute(stamp, q, v, self.latest_reference.at(stamp))

    def _publish_command(self, stamp, tau):
        if self.command_format != 'float64_multi_array':
            return super()._publish_command(stamp, tau)
        values = tau.tolist() if hasattr(tau, 'tolist') else list(tau)
        self.ramp.sent(values)
        self._pack(self._template, self._offset, *values)
        self.pub_command.publish(bytes(self._template))


def main(args=None):
    """Run the sketch as node_main runs the controller."""
    return run(SketchControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
