"""
twolink_ros.formats.cdr against rclpy's (de)serialisation and rosbags', and the nodes' raw input.

The decoder must read every JointState rclpy writes exactly as rclpy reads it (names of
any length and script, empty sequences, any frame_id: CDR alignment depends on them all),
turn every malformed byte string into one MalformedMessage (never another exception,
never a long loop on a huge length), and the controller must read other encodings
through rclpy. A test CDR writer (checked against serialize_message for little-endian)
makes the big-endian bytes for that fallback.
"""

import math
import struct

from hypothesis import given, settings, strategies as st
import pytest
import rclpy
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from support import ROOT
from twolink_ros.formats import cdr
from twolink_ros.ros import conversions as conv

REAL_ARM = ROOT / 'config' / 'real_arm.yaml'
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)  # a third implementation, strict on lengths

text = st.text(st.characters(blacklist_categories=('Cs',), blacklist_characters='\x00'),
               max_size=12)
floats = st.floats(allow_nan=True, allow_infinity=True)


@st.composite
def joint_states(draw):
    """Draw any JointState rclpy can serialise."""
    msg = JointState(name=draw(st.lists(text, max_size=5)),
                     position=draw(st.lists(floats, max_size=5)),
                     velocity=draw(st.lists(floats, max_size=5)),
                     effort=draw(st.lists(floats, max_size=5)))
    msg.header.frame_id = draw(text)
    msg.header.stamp.sec = draw(st.integers(-2**31, 2**31 - 1))
    msg.header.stamp.nanosec = draw(st.integers(0, 999_999_999))
    return msg


def same_floats(a, b) -> bool:
    return len(a) == len(b) and all(x == y or (math.isnan(x) and math.isnan(y))
                                    for x, y in zip(a, b))


def eq_msg(a, b) -> bool:
    """Return True if two JointStates are equal, NaN equal to NaN."""
    return (a.header == b.header and a.name == b.name
            and all(same_floats(getattr(a, f), getattr(b, f))
                    for f in ('position', 'velocity', 'effort')))


def write_joint_state(msg, order: str) -> bytes:
    """Serialise ``msg`` as plain CDR in byte ``order`` ('<' or '>'), written by hand."""
    out = bytearray(b'\x00\x01\x00\x00' if order == '<' else b'\x00\x00\x00\x00')

    def align(size):
        out.extend(b'\x00' * (-(len(out) - 4) % size))

    def u32(n):
        align(4)
        out.extend(struct.pack(order + 'I', n))

    def string(s):
        data = s.encode() + b'\x00'
        u32(len(data))
        out.extend(data)

    def doubles(values):
        u32(len(values))
        if len(values):
            align(8)
            out.extend(struct.pack(f'{order}{len(values)}d', *values))

    out.extend(struct.pack(order + 'iI', msg.header.stamp.sec, msg.header.stamp.nanosec))
    string(msg.header.frame_id)
    u32(len(msg.name))
    for name in msg.name:
        string(name)
    for values in (msg.position, msg.velocity, msg.effort):
        doubles(values)
    return bytes(out)


@settings(max_examples=300, derandomize=True, database=None, deadline=None)
@given(msg=joint_states())
def test_decoder_reads_what_rclpy_writes(msg):
    data = serialize_message(msg)  # padding bytes uninitialised, maybe a padded end
    fields = cdr.decode_joint_state(data, {})
    for order in '<>':  # the test's writer, for the fallback below, writes what rclpy reads
        assert eq_msg(deserialize_message(write_joint_state(msg, order), JointState), msg)
    mine = cdr.decode_joint_state(write_joint_state(msg, '<'), {})
    assert mine[:2] == fields[:2] and all(map(same_floats, mine[2:], fields[2:]))
    assert fields.stamp_ns == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    assert fields.name == tuple(msg.name)
    for field in ('position', 'velocity', 'effort'):
        assert same_floats(getattr(fields, field), getattr(msg, field)), field


def test_repeated_names_come_from_the_cache_and_the_cache_is_bounded():
    cache = {}
    msg = conv.joint_state(5, ('a', 'b'), (0.1, 0.2), (0.3, 0.4))
    first = cdr.decode_joint_state(serialize_message(msg), cache)
    msg.position = [1.0, 2.0]
    again = cdr.decode_joint_state(serialize_message(msg), cache)
    assert again.name is first.name and again.position == (1.0, 2.0)
    for i in range(3 * cdr.NAME_CACHE_SIZE):
        cdr.decode_joint_state(serialize_message(JointState(name=[f'j{i}'])), cache)
        assert len(cache) <= cdr.NAME_CACHE_SIZE


@pytest.mark.parametrize('effort', [(), (0.0, 0.0, 0.0)])
def test_every_cut_of_a_joint_state_is_malformed(effort):
    msg = conv.joint_state(123, ('shoulder', 'elbow', 'gripper'), (0.1, 0.2, 0.0),
                           (0.3, 0.4, 0.0), effort)
    msg.header.frame_id = 'base'
    data = serialize_message(msg)
    assert cdr.decode_joint_state(data, {}).effort == effort
    for end in range(len(write_joint_state(msg, '<'))):  # rclpy may pad the end
        with pytest.raises(cdr.MalformedMessage):
            cdr.decode_joint_state(data[:end], {})


@settings(max_examples=400, derandomize=True, database=None, deadline=None)
@given(msg=joint_states(), at=st.integers(0, 400), value=st.integers(0, 2**32 - 1),
       cut=st.integers(0, 8))
def test_any_corruption_is_malformed_or_a_joint_state(msg, at, value, cut):
    # A length overwritten with anything up to 2**32 - 1, and the tail cut.
    data = bytearray(serialize_message(msg))
    at = 4 + (at % max(1, len(data) - 7)) // 4 * 4
    data[at:at + 4] = struct.pack('<I', value)
    data = bytes(data[:len(data) - cut])
    try:
        fields = cdr.decode_joint_state(data, {})
    except cdr.MalformedMessage:
        return
    assert isinstance(fields.name, tuple) and all(type(n) is str for n in fields.name)


def test_bad_utf8_in_a_name_is_malformed():
    data = bytearray(serialize_message(JointState(name=['ab'])))
    data[data.index(b'ab')] = 0xff
    with pytest.raises(cdr.MalformedMessage):
        cdr.decode_joint_state(bytes(data), {})


def test_float64_array_bytes_are_rclpys_message():
    msg = conv.command([0.0, 0.0, 0.0], ('a', 'b', 'c'))
    command = cdr.Float64ArrayBytes(serialize_message(msg), 3)
    for values in ([1.5, -2.25, 3e300], [0.0, -0.0, 5e-324]):
        back = deserialize_message(command.encode(values), Float64MultiArray)
        assert list(back.data) == values and back.layout == msg.layout
    for size in (0, 1, 6):  # no dim, other sizes: the data found by parsing, not the end
        msg = Float64MultiArray(data=[7.0] * size)
        values = [float(i) for i in range(size)]
        command = cdr.Float64ArrayBytes(serialize_message(msg), size)
        assert list(deserialize_message(command.encode(values), Float64MultiArray).data) \
            == values
    with pytest.raises(ValueError, match='little-endian'):
        cdr.Float64ArrayBytes(b'\x00\x00' + serialize_message(msg)[2:], 6)
    with pytest.raises(ValueError, match='6 data values, expected 2'):
        cdr.Float64ArrayBytes(serialize_message(msg), 2)


@pytest.fixture
def controller():
    """Give a realtime ControllerNode of config/real_arm.yaml in its own context."""
    from twolink_ros.ros.controller_node import ControllerNode
    context = rclpy.Context()
    rclpy.init(args=['--ros-args', '--params-file', str(REAL_ARM), '-r',
                     '__ns:=/test_cdr'], context=context)
    try:
        node = ControllerNode(context=context)
        yield node
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_controller_reads_big_endian_joint_states_through_rclpy(controller):
    msg = conv.joint_state(1_700_000_000_123_456_789, (*controller.joints, 'gripper'),
                           (0.25, -0.5, 0.0), (1.0, -2.0, 0.0))
    big = write_joint_state(msg, '>')
    assert not cdr.is_plain_cdr_le(big)
    little = controller._joint_state_fields(serialize_message(msg))
    assert controller._joint_state_fields(big) == little
    assert little.position == (0.25, -0.5, 0.0)


@pytest.mark.parametrize('order', '<>')
def test_controller_rejects_a_malformed_joint_state_with_the_reason(controller, order):
    # Big-endian bytes go through rclpy, which raises its own error type: caught too.
    msg = conv.joint_state(1, controller.joints, (0.1, 0.2), (0.0, 0.0))
    controller.on_joint_state(write_joint_state(msg, order)[:-1])
    assert controller.guard.counters['rejected_inputs'] == 1
    assert controller.guard.last_error.startswith('joint_states: malformed message')
    assert controller.guard.last_state is None


def write_command(values, order: str) -> bytes:
    """Serialise a Float64MultiArray without layout in byte ``order``, written by hand."""
    head = b'\x00\x01\x00\x00' if order == '<' else b'\x00\x00\x00\x00'
    body = struct.pack(f'{order}III', 0, 0, len(values))  # no dims, data_offset, count
    padding = b'\x00' * 4 if values else b''  # doubles align to 8 after the header
    return head + body + padding + struct.pack(f'{order}{len(values)}d', *values)


@pytest.fixture
def plant():
    """Give a lockstep plant of config/paper.yaml in its own context."""
    from twolink_ros.ros.plant_node import LockstepPlant
    context = rclpy.Context()
    rclpy.init(args=['--ros-args', '--params-file', str(ROOT / 'config' / 'paper.yaml'),
                     '-r', '__ns:=/test_cdr'], context=context)
    try:
        node = LockstepPlant(context=context)
        yield node
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_plant_reads_commands_of_either_byte_order_and_rejects_malformed_ones(plant):
    taken = []
    plant._command_in = lambda tau, arrived: taken.append(tau.tolist())
    for order in '<>':
        data = write_command([0.5, -0.25], order)
        assert deserialize_message(data, Float64MultiArray).data.tolist() == [0.5, -0.25]
        plant.on_command(data)
        plant.on_command(data[:-1])
    assert taken == [[0.5, -0.25], [0.5, -0.25]]
    assert plant.counters['rejected_inputs'] == 2


@st.composite
def float64_arrays(draw):
    """Draw any Float64MultiArray rclpy can serialise (layout dims included)."""
    from std_msgs.msg import MultiArrayDimension
    msg = Float64MultiArray(data=draw(st.lists(floats, max_size=6)))
    msg.layout.dim = [MultiArrayDimension(label=draw(text), size=draw(st.integers(0, 9)),
                                          stride=draw(st.integers(0, 9)))
                      for _ in range(draw(st.integers(0, 3)))]
    msg.layout.data_offset = draw(st.integers(0, 2**32 - 1))
    return msg


@settings(max_examples=200, derandomize=True, database=None, deadline=None)
@given(msg=float64_arrays())
def test_command_decoder_reads_what_rclpy_writes(msg):
    data = serialize_message(msg)
    assert same_floats(cdr.decode_float64_array(data).data, msg.data)
    template = cdr.Float64ArrayBytes(data, len(msg.data))
    values = [float(i) - 0.5 for i in range(len(msg.data))]
    data = template.encode(values)
    back = deserialize_message(data, Float64MultiArray)
    assert list(back.data) == values and back.layout == msg.layout
    rosbags = TYPESTORE.deserialize_cdr(data, 'std_msgs/msg/Float64MultiArray')
    assert rosbags.data.tolist() == values  # a strict reader: the exact length


def test_every_cut_of_a_command_is_malformed():
    msg = conv.command([1.0, 2.0], ('shoulder', 'elbow'))
    data = serialize_message(msg)
    end = cdr._float64_array_data(data)[1] + 16  # rclpy may pad after the data
    for cut in range(end):
        with pytest.raises(cdr.MalformedMessage):
            cdr.decode_float64_array(data[:cut])


@settings(max_examples=100, derandomize=True, database=None, deadline=None)
@given(msg=joint_states(), stamp=st.integers(0, (2**31 - 1) * 10**9 + 999_999_999))
def test_joint_state_bytes_are_rclpys_message(msg, stamp):
    encoder = cdr.JointStateBytes(serialize_message(msg))
    sizes = (len(msg.position), len(msg.velocity), len(msg.effort))
    assert encoder.sizes == sizes
    values = [[float(k * 10 + i) for i in range(n)] for k, n in enumerate(sizes)]
    data = encoder.encode(stamp, *values)
    assert len(data) == len(write_joint_state(msg, '<'))  # the exact length, as DDS sends
    back = deserialize_message(data, JointState)
    assert conv.from_time(back.header.stamp) == stamp
    assert TYPESTORE.deserialize_cdr(data, 'sensor_msgs/msg/JointState').name == msg.name
    assert back.name == msg.name and back.header.frame_id == msg.header.frame_id
    assert [list(back.position), list(back.velocity), list(back.effort)] == values
