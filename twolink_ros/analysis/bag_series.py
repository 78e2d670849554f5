"""
Read a rosbag2 bag written by the node graph back into a ``SimResult``.

The bag is read with ``rosbags`` (MCAP or sqlite3 storage, metadata version 8 or 9);
messages are decoded by its Jazzy typestore, without ROS. Series are joined on the
messages' **header stamps** (integer ns, k * 1e6 at 1 kHz), never on the recording
time, and arrays are matched by joint **name**, never by index.

Layout read (default namespace; ``namespace`` or auto-detection handles another one):

==============================  ==================================  ==================
topic                           type                                becomes
==============================  ==================================  ==================
/joint_states                   sensor_msgs/JointState              q, v (effort is
                                                                    tau of the step
                                                                    before: checked)
/reference                      trajectory_msgs/JointTrajectory     q_d, v_d, a_d (at
                                                                    stamp + time_from_
                                                                    start per point)
/controller/state               sensor_msgs/JointState named        e1, e2, s,
                                '<joint>/<quantity>', in position   phi_hat, tau
/disturbance/torque             trajectory_msgs/JointTrajectory,    tau_d (0 if the
                                effort per point (sensor_msgs/      topic is absent)
                                JointState in older bags)
/disturbance/tip_wrench         geometry_msgs/WrenchStamped         tip_force (held;
                                                                    0 if absent)
/plant/lumped_disturbance       sensor_msgs/JointState, effort      phi (NaN if absent)
/controller/commands, /clock,   (not needed: commands carry no stamp)
/diagnostics
==============================  ==================================  ==================

A step is kept when every needed topic has a message stamped at it; the others are
dropped and counted (a recorder stopped by Ctrl-C leaves the last steps incomplete).
A bag whose metadata.yaml is missing or whose MCAP file is cut short (no summary, a
partial last chunk) is read record by record up to the damage (``bag/salvage.py``, the
reader ``twolink bag reindex`` uses too).

The arm's parameters are not in the bag: tip positions use ``TwoLinkModel(arm)`` with
``arm`` defaulting to ``ArmParameters()`` (the paper's Table 1, as config/paper.yaml).
"""

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np

from twolink_ros.bag.salvage import Salvage, storage_files
from twolink_ros.core.errors import TwolinkError
from twolink_ros.core.model import ArmParameters, TwoLinkModel
from twolink_ros.core.simulation import SimResult
from twolink_ros.names import (CLOCK, COMMANDS, CONTROLLER_STATE, DIAGNOSTICS,
                               DISTURBANCE_TIP, DISTURBANCE_TORQUE, JOINT_STATE_TYPE,
                               JOINT_STATES, LUMPED_DISTURBANCE, REFERENCE, STATE_FIELDS,
                               TYPES)

REQUIRED = (JOINT_STATES, REFERENCE, CONTROLLER_STATE)
# Needed at every kept step when present in the bag; filled in when absent.
OPTIONAL = (DISTURBANCE_TORQUE, LUMPED_DISTURBANCE)
# Fields read from each trajectory point; the first is required, the others default 0.
POINT_FIELDS = {REFERENCE: ('positions', 'velocities', 'accelerations'),
                DISTURBANCE_TORQUE: ('effort',)}


class BagError(TwolinkError):
    """A bag cannot be read or lacks what a SimResult needs; the message says what."""


def _typestore():
    from rosbags.typesys import get_typestore, Stores
    return get_typestore(Stores.ROS2_JAZZY)


@dataclass
class BagRun:
    """
    A bag read back: its ``SimResult`` and what was kept, dropped or filled in.

    ``stamps`` steps were kept; ``dropped`` steps had some but not all needed topics,
    ``missing[topic]`` counts the steps that lacked ``topic``; ``ahead`` counts stamps
    after the plant's last state that carry only inputs (a step the plant never ran).
    ``absent`` lists optional topics without any message in the bag (tau_d and the tip
    force are filled with 0, phi with NaN). ``rejected``
    counts malformed messages (missing joint, wrong length, non-finite value) and
    ``duplicates`` repeated stamps (the first message is kept). ``applied_torque_error``
    [N m] is the largest |effort of joint_states at step k - tau of step k-1| over
    consecutive kept steps (NaN if effort is not recorded). ``recovered`` is true when
    the bag had to be read without its metadata or past damage.
    """

    path: Path
    result: SimResult
    joints: Tuple[str, ...]
    storage: str
    stamps: int
    dropped: int = 0
    ahead: int = 0
    missing: Dict[str, int] = field(default_factory=dict)
    absent: Tuple[str, ...] = ()
    rejected: Dict[str, int] = field(default_factory=dict)
    duplicates: Dict[str, int] = field(default_factory=dict)
    gaps: int = 0
    applied_torque_error: float = float('nan')
    recovered: bool = False
    recovery_note: str = ''

    def summary(self) -> List[str]:
        """Plain lines on how the bag was read, for reports."""
        r = self.result
        span = f'{r.t[0]:.4g} .. {r.t[-1]:.4g} s' if r.t.size else 'empty'
        lines = [f'Bag {self.path} ({self.storage}): {_steps(self.stamps)} kept ({span}), '
                 f'joints {list(self.joints)}.']
        if self.dropped:
            detail = ', '.join(f'{t}: {n}' for t, n in self.missing.items() if n)
            lines.append(f'{_steps(self.dropped)} dropped because a needed topic had no '
                         f'message at that stamp (missing per topic: {detail}).')
        else:
            lines.append('No step dropped: every needed topic has a message at every stamp.')
        if self.ahead:
            lines.append("Inputs stamped after the plant's last state ignored "
                         f'({_steps(self.ahead)} the plant did not run).')
        if self.gaps:
            lines.append(f'{self.gaps} gap(s) in the kept stamps (steps missing inside the '
                         'run).')
        for topic in self.absent:
            filled = 'NaN (phi_hat MSE not available)' if topic == LUMPED_DISTURBANCE else '0'
            lines.append(f'Topic {topic} has no message in the bag: filled with {filled}.')
        for what, counts in (('malformed messages skipped', self.rejected),
                             ('repeated stamps ignored', self.duplicates)):
            for topic, n in counts.items():
                if n:
                    lines.append(f'{n} {what} on {topic}.')
        if np.isfinite(self.applied_torque_error):
            lines.append(f"joint_states effort vs the previous step's command: max "
                         f'difference {self.applied_torque_error:.3g} N m.')
        if self.recovered:
            lines.append(f'Recovered: {self.recovery_note}')
        lines.append('Tip positions computed with the Table 1 arm (ArmParameters()); the '
                     'arm parameters are not recorded in the bag.')
        return lines


def _steps(n: int) -> str:
    return f'{n} step' if n == 1 else f'{n} steps'


# --- raw access -------------------------------------------------------------------------


def _resolve(path: Path) -> Path:
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    if path.is_dir() and not (path / 'metadata.yaml').exists() \
            and not storage_files(path):
        subs = [p for p in path.iterdir() if p.is_dir() and (p / 'metadata.yaml').exists()]
        if len(subs) == 1:
            return subs[0]
        raise BagError(f'{path}: not a rosbag2 bag (no metadata.yaml, .mcap or .db3)')
    return path


def _raw_rosbags(path: Path, topics: Optional[Sequence[str]]):
    from rosbags.rosbag2 import Reader
    reader = Reader(path)
    reader.open()
    try:
        files = [f.suffix for f in storage_files(path)]
        storage = 'mcap' if '.mcap' in files else 'sqlite3' if '.db3' in files else 'unknown'
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, _, raw in reader.messages(connections=conns):
            yield storage, conn.topic, conn.msgtype, raw
    finally:
        reader.close()


def _why(err: Exception) -> str:
    return f'{type(err).__name__}: {err}' if str(err) else type(err).__name__


class _RawReader:
    """Iterate (topic, msgtype, raw CDR) of a bag, tolerating a damaged or partial one."""

    def __init__(self, path: Path):
        self.path = _resolve(Path(path))
        self.storage = 'unknown'
        self.recovered = False
        self.note = ''

    def topics(self) -> Dict[str, str]:
        """Topic -> message type of every connection (reads the whole bag if damaged)."""
        try:
            from rosbags.rosbag2 import Reader
            with Reader(self.path) as reader:
                return {c.topic: c.msgtype for c in reader.connections}
        except Exception:  # noqa: B902 -- any failure: fall back to scanning records
            return {topic: msgtype for topic, msgtype, _ in self.messages(None)}

    def messages(self, topics: Optional[Sequence[str]]) -> Iterator[Tuple[str, str, bytes]]:
        """(topic, msgtype, raw) in recording order; stop quietly at damage."""
        if self.path.is_dir() and (self.path / 'metadata.yaml').exists():
            seen = 0
            try:
                for storage, topic, msgtype, raw in _raw_rosbags(self.path, topics):
                    self.storage = storage
                    seen += 1
                    yield topic, msgtype, raw
                return
            except Exception as err:  # noqa: B902 -- rosbags raises many types on damage
                if seen:
                    self.recovered = True
                    self.note = f'reading stopped after {seen} messages ({_why(err)}).'
                    return
                self.note = f'rosbags could not open it ({_why(err)}); read record by record. '
        else:
            self.note = 'no metadata.yaml; storage files read record by record. '
        self.recovered = True
        for file in storage_files(self.path):
            salvage = Salvage(file)
            self.storage = salvage.storage
            try:
                for channel, _, raw in salvage.messages(topics):
                    yield channel.topic, channel.msgtype, raw
            except Exception as err:  # noqa: B902 -- a damaged file raises many types
                self.note += (f'{file.name}: stopped after {salvage.total} messages '
                              f'({_why(err)}). ')
            else:
                if salvage.lost:
                    self.note += (f'{file.name}: read {salvage.total} messages; lost '
                                  f'{salvage.lost}. ')


# --- decoding ---------------------------------------------------------------------------


def _stamp(msg) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _pick(values, index, n_names):
    values = np.asarray(values, dtype=float)
    if values.shape != (n_names,):
        return None
    out = values[index]
    return out if np.all(np.isfinite(out)) else None


class _Series:
    """Per-topic store: stamp -> tuple of arrays, with duplicate and reject counts."""

    def __init__(self):
        self.data: Dict[int, tuple] = {}
        self.rejected = 0
        self.duplicates = 0

    def add(self, stamp: int, values):
        if values is None:
            self.rejected += 1
        elif stamp in self.data:
            self.duplicates += 1
        else:
            self.data[stamp] = values


class _Index:
    """Positions of ``joints`` in a name list, cached per distinct list."""

    def __init__(self, joints):
        self.joints = list(joints)
        self.cache = {}

    def __call__(self, names):
        key = tuple(names)
        if key not in self.cache:
            if len(set(key)) != len(key) or any(j not in key for j in self.joints):
                self.cache[key] = None
            else:
                self.cache[key] = np.array([key.index(j) for j in self.joints])
        return self.cache[key]


def _samples(kind, msg, index: _Index, state_index: _Index):
    """Return [(stamp, values)] of one message (several for a trajectory), or None."""
    if hasattr(msg, 'points'):
        return _decode_points(POINT_FIELDS[kind], msg, index)
    values = _decode(kind, msg, index, state_index)
    return None if values is None else [(_stamp(msg), values)]


def _decode_points(fields, msg, index: _Index):
    idx = index(msg.joint_names)
    if idx is None or not msg.points:
        return None
    n, header, zeros = len(msg.joint_names), _stamp(msg), np.zeros(len(idx))
    out = []
    for p in msg.points:
        offset = int(p.time_from_start.sec) * 1_000_000_000 + int(p.time_from_start.nanosec)
        values = []
        for i, name in enumerate(fields):
            raw = getattr(p, name)
            value = zeros if i and not len(raw) else _pick(raw, idx, n)
            if value is None:
                return None
            values.append(value)
        out.append((header + offset, tuple(values)))
    return out


def _decode(kind, msg, index: _Index, state_index: _Index):
    if kind == JOINT_STATES:
        idx = index(msg.name)
        if idx is None:
            return None
        n = len(msg.name)
        q, v = _pick(msg.position, idx, n), _pick(msg.velocity, idx, n)
        effort = _pick(msg.effort, idx, n) if len(msg.effort) else np.full(len(idx), np.nan)
        return None if q is None or v is None or effort is None else (q, v, effort)
    if kind in (DISTURBANCE_TORQUE, LUMPED_DISTURBANCE):
        idx = index(msg.name)
        eff = None if idx is None else _pick(msg.effort, idx, len(msg.name))
        return None if eff is None else (eff,)
    if kind == CONTROLLER_STATE:
        idx = state_index(msg.name)
        vals = None if idx is None else _pick(msg.position, idx, len(msg.name))
        return None if vals is None else tuple(vals.reshape(len(STATE_FIELDS), -1))
    if kind == DISTURBANCE_TIP:
        f = np.array([msg.wrench.force.x, msg.wrench.force.y], dtype=float)
        return (f,) if np.all(np.isfinite(f)) else None
    return None


def _namespace(topics: Dict[str, str], namespace: Optional[str]) -> str:
    if namespace is not None:
        return '/' + namespace.strip('/') if namespace.strip('/') else ''
    if '/' + JOINT_STATES in topics:
        return ''
    found = [t[:-len(JOINT_STATES) - 1] for t, ty in topics.items()
             if t.endswith('/' + JOINT_STATES) and ty == JOINT_STATE_TYPE]
    return found[0] if len(found) == 1 else ''


def _first_joint_names(raw: _RawReader, ns: str, store) -> Tuple[str, ...]:
    for want in (REFERENCE, JOINT_STATES):
        for topic, msgtype, data in raw.messages([f'{ns}/{want}']):
            msg = store.deserialize_cdr(data, msgtype)
            return tuple(msg.joint_names if want == REFERENCE else msg.name)
    return ()


def read_bag(path, arm: Optional[ArmParameters] = None, label: str = 'unknown',
             joints: Optional[Sequence[str]] = None,
             namespace: Optional[str] = None) -> BagRun:
    """
    Read the bag at ``path`` (folder, or an .mcap/.db3 file) into a ``BagRun``.

    ``joints`` defaults to the joint names of the first /reference message (else of the
    first /joint_states); ``label`` becomes ``SimResult.controller`` (the controller
    kind is not recorded). ``arm`` [Table 1 by default] is used for the tip positions.
    Raises BagError if the bag cannot be read or a needed topic is missing.
    """
    raw = _RawReader(Path(path))
    topics = raw.topics()
    ns = _namespace(topics, namespace)
    names = {kind: (kind if kind.startswith('/') else f'{ns}/{kind}') for kind in TYPES}
    missing_topics = [names[k] for k in REQUIRED if names[k] not in topics]
    if missing_topics:
        raise BagError(f'{raw.path}: bag has no {", ".join(missing_topics)} (topics: '
                       f'{", ".join(sorted(topics)) or "none"})')
    store = _typestore()
    joints = tuple(joints) if joints else _first_joint_names(raw, ns, store)
    if len(joints) != 2:
        raise BagError(f'{raw.path}: expected 2 joints, the bag names {list(joints)}; '
                       'pass joints=')
    index = _Index(joints)
    state_index = _Index([f'{j}/{f}' for f in STATE_FIELDS for j in joints])
    kinds = {names[k]: k for k in (*REQUIRED, *OPTIONAL, DISTURBANCE_TIP)}
    series = {k: _Series() for k in kinds.values()}
    for topic, msgtype, data in raw.messages(list(kinds)):
        kind = kinds[topic]
        try:
            samples = _samples(kind, store.deserialize_cdr(data, msgtype), index,
                               state_index)
        except Exception:  # noqa: B902 -- a corrupt or foreign message counts as rejected
            samples = None
        for stamp, values in samples or [(0, None)]:
            series[kind].add(stamp, values)
    # An optional topic counts as absent when no message of it was recorded at all (the
    # recorder may create a connection for a topic nobody published).
    recorded = {k for k, s in series.items() if s.data or s.rejected}
    present = list(REQUIRED) + [k for k in OPTIONAL if k in recorded]
    absent = tuple(names[k] for k in (*OPTIONAL, DISTURBANCE_TIP) if k not in recorded)
    union = set().union(*(series[k].data for k in present))
    kept = sorted(set.intersection(*(set(series[k].data) for k in present)))
    if not kept:
        raise BagError(f'{raw.path}: no stamp has a message on every needed topic '
                       f'({", ".join(names[k] for k in present)})')
    # Inputs (reference, disturbance) stamped after the plant's last state belong to a
    # step the plant never ran (the run ended): not data lost, so not counted as dropped.
    last_state = max(series[JOINT_STATES].data, default=-1)
    ahead = {s for s in union if s > last_state}
    union -= ahead
    run = BagRun(path=raw.path, result=_assemble(kept, series, joints, arm, label),
                 joints=joints, storage=raw.storage, stamps=len(kept),
                 dropped=len(union) - len(kept), ahead=len(ahead),
                 missing={names[k]: len(union - set(series[k].data)) for k in present},
                 absent=absent,
                 rejected={names[k]: s.rejected for k, s in series.items()},
                 duplicates={names[k]: s.duplicates for k, s in series.items()},
                 recovered=raw.recovered, recovery_note=raw.note.strip())
    steps = np.diff(np.asarray(kept, dtype=np.int64))
    if steps.size:
        run.gaps = int(np.count_nonzero(steps > np.min(steps)))
    run.applied_torque_error = _applied_torque_error(kept, series)
    return run


def load_result(path, **kwargs) -> SimResult:
    """``read_bag(path, **kwargs).result``."""
    return read_bag(path, **kwargs).result


def _assemble(kept, series, joints, arm, label) -> SimResult:
    n = len(kept)

    def _column(kind, i, default=np.nan):
        data = series[kind].data
        if not data:
            return np.full((n, 2), default)
        return np.array([data[s][i] for s in kept], dtype=float).reshape(n, 2)
    tip = series[DISTURBANCE_TIP].data
    if tip:
        tip_stamps = np.array(sorted(tip), dtype=np.int64)
        tip_values = np.array([tip[s][0] for s in tip_stamps])
        pos = np.searchsorted(tip_stamps, np.asarray(kept, dtype=np.int64), side='right') - 1
        tip_force = np.where((pos >= 0)[:, None], tip_values[np.maximum(pos, 0)], 0.0)
    else:
        tip_force = np.zeros((n, 2))
    state = {f: _column(CONTROLLER_STATE, i) for i, f in enumerate(STATE_FIELDS)}
    q, q_d = _column(JOINT_STATES, 0), _column(REFERENCE, 0)
    model = TwoLinkModel(arm or ArmParameters())
    return SimResult(
        t=np.asarray(kept, dtype=np.int64) * 1e-9, q=q, v=_column(JOINT_STATES, 1),
        q_d=q_d, v_d=_column(REFERENCE, 1), a_d=_column(REFERENCE, 2),
        tau=state['tau'], tau_d=_column(DISTURBANCE_TORQUE, 0, 0.0), tip_force=tip_force,
        phi=_column(LUMPED_DISTURBANCE, 0), phi_hat=state['phi_hat'], e1=state['e1'],
        e2=state['e2'], s=state['s'], tip=model.tip_position(q.T).T.reshape(n, 2),
        tip_d=model.tip_position(q_d.T).T.reshape(n, 2), controller=label)


def _applied_torque_error(kept, series) -> float:
    js, cs = series[JOINT_STATES].data, series[CONTROLLER_STATE].data
    tau_index = STATE_FIELDS.index('tau')
    worst = float('nan')
    for prev, cur in zip(kept[:-1], kept[1:]):
        effort = js[cur][2]
        if np.all(np.isfinite(effort)):
            diff = float(np.max(np.abs(effort - cs[prev][tau_index])))
            worst = diff if not worst >= diff else worst
    return worst


# --- writing (tests, offline runs as bags) ----------------------------------------------


def write_result_bag(result: SimResult, path, joints: Sequence[str] = ('joint1', 'joint2'),
                     storage: str = 'mcap', extra_joints: Sequence[str] = (),
                     reverse_order: bool = False, tip_wrench: bool = True,
                     lumped: bool = True, stop_after: Optional[Dict[str, int]] = None,
                     points_per_message: int = 1) -> Path:
    """
    Write ``result`` as the graph records it (layout of the module docstring).

    Used by the tests and to turn an offline run into a bag. ``extra_joints`` adds
    joints (e.g. a gripper) to /joint_states and ``reverse_order`` lists its joints in
    reverse, as a real arm driver may, so readers must match by name. ``stop_after[topic]``
    writes only the first n messages of that topic (a recorder stopped early).
    /reference and /disturbance/torque carry ``points_per_message`` points per message,
    one step apart, as the trajectory and disturbance nodes publish them.
    /joint_states effort at step k is tau of step k-1 (0 at k = 0), as the plant reports
    the torque it applied during the previous period. Storage: 'mcap' or 'sqlite3';
    metadata version 9.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    store = _typestore()
    T = store.types
    plugin = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}[storage]
    order = list(joints)
    js_order = list(reversed(joints)) if reverse_order else order
    js_perm = [order.index(j) for j in js_order]
    js_names = js_order + list(extra_joints)
    path = Path(path)
    stop_after = stop_after or {}
    counts: Dict[str, int] = {}

    def _vec(row, perm=None, pad=0):
        row = np.asarray(row, dtype=float)
        return np.array(list(row if perm is None else row[perm]) + [0.0] * pad)

    with Writer(path, version=9, storage_plugin=plugin) as writer:
        conns = {}
        for topic, msgtype in (('/clock', TYPES[CLOCK]),
                               ('/' + JOINT_STATES, TYPES[JOINT_STATES]),
                               ('/' + REFERENCE, TYPES[REFERENCE]),
                               ('/' + DISTURBANCE_TORQUE, TYPES[DISTURBANCE_TORQUE]),
                               ('/' + DISTURBANCE_TIP, TYPES[DISTURBANCE_TIP]),
                               ('/' + CONTROLLER_STATE, TYPES[CONTROLLER_STATE]),
                               ('/' + COMMANDS, TYPES[COMMANDS]),
                               ('/' + LUMPED_DISTURBANCE, TYPES[LUMPED_DISTURBANCE]),
                               ('/diagnostics', TYPES[DIAGNOSTICS])):
            if (topic == '/' + DISTURBANCE_TIP and not tip_wrench) or (
                    topic == '/' + LUMPED_DISTURBANCE and not lumped):
                continue
            conns[topic] = writer.add_connection(topic, msgtype, typestore=store)

        def _put(topic, msg, when):
            if topic not in conns:
                return
            counts[topic] = counts.get(topic, 0) + 1
            if counts[topic] > stop_after.get(topic, 1 << 62):
                return
            writer.write(conns[topic], when, store.serialize_cdr(msg, msg.__msgtype__))

        dim = T['std_msgs/msg/MultiArrayDimension'](label='joints', size=len(joints),
                                                    stride=len(joints))
        layout = T['std_msgs/msg/MultiArrayLayout'](dim=[dim], data_offset=0)
        Point = T['trajectory_msgs/msg/JointTrajectoryPoint']
        empty = np.zeros(0)

        def _window(k0, point):
            t0 = int(round(result.t[k0] * 1e9))
            header = T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
                sec=t0 // 1_000_000_000, nanosec=t0 % 1_000_000_000), frame_id='')
            points = []
            for k in range(k0, min(k0 + points_per_message, result.t.size)):
                offset = int(round(result.t[k] * 1e9)) - t0
                points.append(point(k, T['builtin_interfaces/msg/Duration'](
                    sec=offset // 1_000_000_000, nanosec=offset % 1_000_000_000)))
            return T[TYPES[REFERENCE]](header=header, joint_names=order, points=points)

        for k in range(result.t.size):
            ns = int(round(result.t[k] * 1e9))
            stamp = T['builtin_interfaces/msg/Time'](sec=ns // 1_000_000_000,
                                                     nanosec=ns % 1_000_000_000)
            header = T['std_msgs/msg/Header'](stamp=stamp, frame_id='')
            n_extra = len(extra_joints)
            _put('/clock', T[TYPES[CLOCK]](clock=stamp), ns)
            if k % points_per_message == 0:
                _put('/' + REFERENCE, _window(k, lambda i, offset: Point(
                    positions=_vec(result.q_d[i]), velocities=_vec(result.v_d[i]),
                    accelerations=_vec(result.a_d[i]), effort=empty,
                    time_from_start=offset)), ns + 1000)
                _put('/' + DISTURBANCE_TORQUE, _window(k, lambda i, offset: Point(
                    positions=empty, velocities=empty, accelerations=empty,
                    effort=_vec(result.tau_d[i]), time_from_start=offset)), ns + 2000)
            force = T['geometry_msgs/msg/Vector3'](x=float(result.tip_force[k, 0]),
                                                   y=float(result.tip_force[k, 1]), z=0.0)
            wrench = T['geometry_msgs/msg/Wrench'](
                force=force, torque=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0))
            _put('/' + DISTURBANCE_TIP,
                 T[TYPES[DISTURBANCE_TIP]](header=header, wrench=wrench), ns + 2500)
            applied = result.tau[k - 1] if k else np.zeros(2)
            _put('/' + JOINT_STATES, T[JOINT_STATE_TYPE](
                header=header, name=js_names, position=_vec(result.q[k], js_perm, n_extra),
                velocity=_vec(result.v[k], js_perm, n_extra),
                effort=_vec(applied, js_perm, n_extra)), ns + 3000)
            state_names = [f'{j}/{f}' for f in STATE_FIELDS for j in order]
            values = np.concatenate([_vec(getattr(result, f)[k]) for f in STATE_FIELDS])
            _put('/' + CONTROLLER_STATE, T[JOINT_STATE_TYPE](
                header=header, name=state_names, position=values, velocity=np.zeros(0),
                effort=np.zeros(0)), ns + 4000)
            _put('/' + COMMANDS, T[TYPES[COMMANDS]](layout=layout, data=np.asarray(
                result.tau[k], dtype=float)), ns + 4500)
            _put('/' + LUMPED_DISTURBANCE, T[JOINT_STATE_TYPE](
                header=header, name=order, position=np.zeros(0), velocity=np.zeros(0),
                effort=_vec(result.phi[k])), ns + 5000)
            if k % 1000 == 0:
                status = T['diagnostic_msgs/msg/DiagnosticStatus'](
                    level=0, name='plant', message='ok', hardware_id='sim', values=[
                        T['diagnostic_msgs/msg/KeyValue'](key='step', value=str(k))])
                _put('/diagnostics', T[TYPES[DIAGNOSTICS]](header=header, status=[status]),
                     ns + 6000)
    return path
