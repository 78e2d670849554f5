"""
Declarative parameter schema of every node: names, types, defaults, bounds, choices.

One table per node of the package (``NODE_SCHEMAS``: the four of a scenario,
``SCHEMAS``, plus the recorder and the player); nested YAML keys become dotted names
(``absmc.k2``). The offline simulation and the nodes read the same table: the nodes
declare each entry as a ROS parameter of its type (``ParamSpec.kind``) with its
description, range, choices and read-only flag. ``check`` checks one value against its
entry; the configs built from a node's values, and ``validate_node``, the one check of
them all, are ``twolink_ros.core.builders``'. A parameter that a config dataclass holds
takes its default, bounds and choices (and its description, if the field has one) from
that field (``from_field``: ``validate.bounded``), which its dataclass enforces too, so
each bound is written once; a node-only parameter's bounds are written here, its one
place (test_validation checks that no bound is written twice).
"""

from dataclasses import dataclass, MISSING
import difflib
from typing import Any, Dict, List, Optional

from twolink_ros.core.controllers import ControllerConfig, describe_laws, LAWS
from twolink_ros.core.disturbances import Impulse, Noise, Pulse, Sine, Step
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.model import ArmParameters, Friction, URDF_GRAVITY, UrdfArm
from twolink_ros.core.plant import PlantConfig
from twolink_ros.core.real_arm import Actuator, ArmPhysics, Sensor
from twolink_ros.core.references import QuinticReference, SineReference, WaypointReference
from twolink_ros.core.safety import SafetyConfig
from twolink_ros.core.topics import TYPES
from twolink_ros.core.validate import boolean, Bounds, bounds_of, field_of, finite

DEFAULT_JOINTS = ('joint1', 'joint2')
MODES = ('lockstep', 'realtime')
TRAJECTORY_TYPES = ('sine', 'quintic', 'waypoints')
CONTROLLER_TYPES = tuple(LAWS)  # the controller registry
COMMAND_FORMATS = ('float64_multi_array', 'joint_state')
STORAGES = ('mcap', 'sqlite3')  # twolink_ros.bag.writer.STORAGES (test_validation checks)
KINDS = ('bool', 'integer', 'double', 'string', 'double_array', 'string_array')


@dataclass(frozen=True)
class ParamSpec:
    """
    One parameter: dotted name, default (fixes the type), description and limits.

    ``minimum`` is inclusive unless ``exclusive_minimum`` (a value that must be > 0);
    for lists the bounds apply to every element. ``choices`` lists the allowed strings.
    ``kind`` is the ROS parameter type; it follows from the default unless the
    default is None (declared without a value, e.g. the player's ``topics``).
    ``one_for_all``: a per-joint list that also takes one number (or a list of one) as
    the value of every joint (ABSMC's k2). ``source``: (config dataclass, field) whose
    ``bounded`` bounds the parameter has (``from_field``), instead of bounds of its own.
    """

    name: str
    default: Any
    description: str
    read_only: bool = False
    minimum: Optional[float] = None
    maximum: Optional[float] = None
    exclusive_minimum: bool = False
    choices: Optional[tuple] = None
    kind: str = ''
    one_for_all: bool = False
    source: Optional[tuple] = None

    def __post_init__(self):
        if self.source is not None:
            if (self.minimum, self.maximum, self.exclusive_minimum, self.choices) != (
                    None, None, False, None):
                owner, attr = self.source
                raise ValueError(f'{self.name}: its bounds are those of {owner.__name__}.'
                                 f'{attr}: write them there only')
            bounds = bounds_of(*self.source)
            for key, value in (('minimum', bounds.minimum), ('maximum', bounds.maximum),
                               ('exclusive_minimum', bounds.exclusive),
                               ('choices', bounds.choices)):
                object.__setattr__(self, key, value)
        if not self.kind:
            object.__setattr__(self, 'kind', _kind_of(self.default))
        if self.kind not in KINDS:
            raise ValueError(f'{self.name}: kind {self.kind!r} is not one of {KINDS}')

    @property
    def bounds(self) -> Bounds:
        """Return the bounds: its source field's, else its own."""
        if self.source is not None:
            return bounds_of(*self.source)
        return Bounds(self.minimum, self.maximum, self.exclusive_minimum, self.choices)

    def bounds_text(self) -> str:
        """Describe the bounds, e.g. ``> 0`` or ``>= 1, <= 1000`` ('' without any)."""
        return self.bounds.text()


def from_field(name: str, owner, attr: str = '', description: str = '',
               **options) -> ParamSpec:
    """
    Return the spec of parameter ``name`` that field ``attr`` of dataclass ``owner`` holds.

    ``attr`` defaults to the last part of ``name``. The spec has the field's default
    (unless ``options`` give one), its bounds and choices, and its description unless
    ``description`` is given; ``options`` are the other ParamSpec fields.
    """
    attr = attr or name.rpartition('.')[2]
    field = field_of(owner, attr)
    if 'default' not in options:
        options['default'] = _listed(field.default if field.default is not MISSING
                                     else field.default_factory())
    return ParamSpec(name, description=description or field.metadata['description'],
                     source=(owner, attr), **options)


def _kind_of(default) -> str:
    if isinstance(default, bool):
        return 'bool'
    if isinstance(default, int):
        return 'integer'
    if isinstance(default, float):
        return 'double'
    if isinstance(default, str):
        return 'string'
    if isinstance(default, list) and default and all(isinstance(v, str) for v in default):
        return 'string_array'
    if isinstance(default, list) and all(isinstance(v, float) for v in default):
        return 'double_array'
    raise ValueError(f'no parameter kind for the default {default!r}')


def _arm_specs(prefix: str, what: str, read_only: bool = False) -> List[ParamSpec]:
    units = {'m1': 'kg', 'm2': 'kg', 'l1': 'm', 'l2': 'm', 'p1': 'm', 'p2': 'm',
             'I1': 'kg m^2', 'I2': 'kg m^2', 'g': 'm/s^2'}
    return [from_field(f'{prefix}.{k}', ArmParameters, k, f'{what} {k} [{u}] (Table 1)',
                       read_only=read_only) for k, u in units.items()]


def _urdf_specs(prefix: str) -> List[ParamSpec]:
    """Return the specs of an arm of a URDF, not the paper's closed form (``UrdfArm``)."""
    return [
        ParamSpec(f'{prefix}.urdf', '', "the arm's URDF (a path or a package:// URL), "
                  'modelled through Pinocchio for the joints named in `joints`, in chain '
                  f"order; '' = the paper's two-link arm in closed form ({prefix}.m1 .. "
                  f'{prefix}.g)', read_only=True),
        ParamSpec(f'{prefix}.tip_frame', '', 'URDF link or frame whose point the tip force '
                  "acts on, moved by every modelled joint ('' = the last link; with "
                  '`joints` given, the last link their last joint moves)', read_only=True),
        ParamSpec(f'{prefix}.gravity', list(URDF_GRAVITY), "URDF arm: gravity in the URDF's "
                  'base frame [m/s^2]', read_only=True),
    ]


def _disturbance_specs(prefix: str, unit: str) -> List[ParamSpec]:
    p = f'{prefix}.'
    return [
        ParamSpec(p + 'pulse.start', Pulse.start, 'pulse start [s]'),
        from_field(p + 'pulse.width', Pulse, description='pulse width [s]'),
        ParamSpec(p + 'pulse.amplitude', list(Pulse.amplitude), f'pulse amplitude [{unit}]'),
        ParamSpec(p + 'impulse.time', Impulse.time, 'impulse time [s]'),
        from_field(p + 'impulse.width', Impulse, description='impulse width [s]'),
        ParamSpec(p + 'impulse.area', list(Impulse.area), f'impulse area [{unit} s]'),
        ParamSpec(p + 'step.start', Step.start, 'step start [s]'),
        ParamSpec(p + 'step.amplitude', list(Step.amplitude), f'step amplitude [{unit}]'),
        ParamSpec(p + 'sine.start', Sine.start, 'sine start [s]'),
        ParamSpec(p + 'sine.amplitude', list(Sine.amplitude), f'sine amplitude [{unit}]'),
        from_field(p + 'sine.frequency', Sine, description='sine frequency [rad/s]'),
        from_field(p + 'noise.std', Noise, description=f'noise standard deviation [{unit}]'),
        from_field(p + 'noise.seed', Noise, description='noise seed'),
    ]


def _listed(value):
    """Return a tuple default as the list a parameter holds."""
    return list(value) if isinstance(value, tuple) else value


def _gain(law: str, gains, gain: str) -> ParamSpec:
    # Changeable at run time; a default of one value in a list is a gain per joint that
    # one number sets for every joint.
    default = getattr(gains, gain)
    return from_field(f'{law}.{gain}', gains, gain,
                      one_for_all=isinstance(default, tuple) and len(default) == 1)


def _safety(field: str, description: str) -> ParamSpec:
    # A safety parameter, changeable at run time, with the upper bound that keeps it one.
    bounds = bounds_of(SafetyConfig, field)
    return from_field(f'safety.{field}', SafetyConfig, field, f'{description}; at most '
                      f'{bounds.maximum:g}: beyond it {bounds.why}')


COMMON = [
    ParamSpec('joints', None, 'joint names, in the order of every array (unset: the '
              "controller's, else the plant's, and theirs are those of their URDF from "
              'its root to the tip frame; without a URDF joint1, joint2, the paper arm)',
              read_only=True, kind='string_array'),
    ParamSpec('mode', 'lockstep', 'lockstep (plant owns sim time, waits for every input) '
              'or realtime (wall clock, zero-order hold)', read_only=True, choices=MODES),
    from_field('rate', PlantConfig, description='control and publish rate [Hz]',
               read_only=True),
]

PLANT = COMMON + [
    from_field('engine', PlantConfig, description="what integrates the arm: 'rk4' (the "
               "package's RK4 of eq. (27)/(36) on its own model) or 'mujoco' (MuJoCo's model "
               'of the same URDF and its RK4; docs/ENGINES.md)', read_only=True),
    from_field('substeps', PlantConfig, description='lockstep: integrator steps per control '
               'period (RK4, or MuJoCo RK4 steps with engine mujoco)', read_only=True),
    ParamSpec('realtime_substeps', 1, 'realtime: RK4 substeps per tick; one is about 8e-6 '
              'rad off a fine step on the paper run, far below any tracking error, at a '
              'tenth of the cost of ten (BENCHMARKS.md)', read_only=True, minimum=1,
              maximum=1000),
    ParamSpec('duration', 20.0, 'run length [s]: sim time in lockstep, wall time from the '
              'first tick in realtime (ticks a loaded machine misses are skipped and '
              'counted, missed_ticks); the plant stops after it (0 = until stopped; an '
              'offline run needs > 0)', minimum=0.0),
    ParamSpec('initial_position', list(PlantConfig.initial_position), 'q(0) [rad]',
              read_only=True),
    ParamSpec('initial_velocity', list(PlantConfig.initial_velocity), 'dq(0) [rad/s]',
              read_only=True),
    ParamSpec('tip_force', list(PlantConfig.tip_force), 'constant tip contact force h_e [N]'),
    from_field('friction.viscous', Friction, description='viscous friction F_v [N m s/rad]'),
    from_field('friction.coulomb', Friction, description='Coulomb friction F_s [N m]'),
    # What a real arm adds (core/real_arm.py, docs/ENGINES.md); every one off by default.
    ParamSpec('arm_data', '', 'a config/arm_data file (a path or a package:// URL) whose '
              'published armature and friction (viscous, Coulomb; kept from friction.* if '
              "it has none) the plant takes, for the arm's joints in their order; '' = "
              'none. armature and friction.viscous/coulomb are then left unset',
              read_only=True),
    from_field('armature', ArmPhysics, description='rotor inertia reflected to each joint '
               '[kg m^2], added to B(q) (one value: every joint); the controller does not '
               'know it; engine mujoco only', read_only=True),
    from_field('friction.static', ArmPhysics, 'static_friction', 'Stribeck: static '
               'friction F_st >= F_s [N m] per joint (one value: every joint; 0 = F_s '
               'sgn(dq) alone); engine mujoco only', read_only=True),
    from_field('friction.stribeck_velocity', ArmPhysics, description='Stribeck velocity v_s '
               '[rad/s]: the dry friction is (F_s + (F_st - F_s) exp(-(dq / v_s)^2)) sgn(dq)',
               read_only=True),
    from_field('payload.mass', ArmPhysics, 'payload_mass', 'a point mass fixed to the tip '
               'frame [kg] that the controller does not know (0 = none); engine mujoco only',
               read_only=True),
    ParamSpec('payload.com', list(ArmPhysics.payload_com), "the payload's centre of mass "
              '(x, y, z) in the tip frame [m]', read_only=True),
    from_field('sensor.counts_per_revolution', Sensor, description='encoder resolution '
               '[counts/rev]: joint_states positions in whole counts (0 = exact)',
               read_only=True),
    from_field('sensor.position_noise', Sensor, description='standard deviation of the '
               'position reading noise [rad], Gaussian from sensor.seed (0 = none)',
               read_only=True),
    from_field('sensor.velocity', Sensor, description="joint_states velocity: 'true' (the "
               "plant's) or 'finite_difference' (of the measured positions over the period, "
               'low-passed at sensor.velocity_cutoff)', read_only=True),
    from_field('sensor.velocity_cutoff', Sensor, description='first-order low-pass of the '
               'finite-difference velocity [Hz] (0 = unfiltered)', read_only=True),
    from_field('sensor.seed', Sensor, description='seed of the position noise',
               read_only=True),
    from_field('actuator.latency', Actuator, description='command latency [control '
               'periods]: the command of step k is applied from step k + latency (zero '
               'torque before)', read_only=True),
    from_field('actuator.bandwidth', Actuator, description='first-order torque lag '
               'bandwidth [Hz] (0 = none)', read_only=True),
    from_field('actuator.rate_limit', Actuator, description='torque rate limit [N m/s] '
               '(0 = none)', read_only=True),
    ParamSpec('disturbance_input', True, 'lockstep: wait for the joint disturbance each step',
              read_only=True),
    ParamSpec('tip_wrench_input', False, 'lockstep: wait for the tip wrench each step',
              read_only=True),
    ParamSpec('wait_for_subscribers', 1, 'start (lockstep: the first step, realtime: the '
              'first tick) once joint_states has this many subscribers (the controller, '
              'plus a recorder or a test)', minimum=1),
    ParamSpec('autostart', True, 'start as soon as every peer is connected; false: also '
              'wait for a call of ~/start (std_srvs/Trigger)', read_only=True),
    ParamSpec('input_timeout', 5.0, 'lockstep: report a silent input after this [s] (wall)',
              minimum=0.01),
    ParamSpec('clock_rate', 0.0, 'lockstep: publish /clock at this rate of sim time [Hz], '
              'every control step when 0 or above rate; /clock is also published whenever '
              'the plant has to wait for an input', read_only=True, minimum=0.0),
    ParamSpec('command_timeout', 0.05, 'realtime: apply command_timeout_action when the '
              'command is older than this [s]', minimum=0.0),
    ParamSpec('command_timeout_action', 'zero', "realtime: on a command timeout, 'zero' "
              "torque or 'damping' (-command_timeout_damping dq), as ros2_control's "
              "cmd_timeout and UR's receive timeout", choices=('zero', 'damping')),
    ParamSpec('command_timeout_damping', 0.5, 'realtime: damping of the timeout action '
              '[N m s/rad]', minimum=0.0),
    ParamSpec('joint_commands_topic', 'joint_commands', 'also take the command as '
              'sensor_msgs/JointState efforts (matched by joint name) on this topic, as '
              "ros2_control's joint_state_topic_hardware_interface publishes them; '' = off",
              read_only=True),
] + _arm_specs('arm', 'plant', read_only=True) + _urdf_specs('arm')

# Trajectory and disturbance nodes: samples per message.
SOURCE = [
    ParamSpec('points_per_message', 1, 'samples per message, one control period apart '
              '(JointTrajectory points); lockstep publishes them ahead of the plant, '
              'realtime every points_per_message periods', read_only=True, minimum=1,
              maximum=10000),
]

TRAJECTORY = COMMON + SOURCE + [
    ParamSpec('type', 'sine', 'sine, quintic or waypoints', read_only=True,
              choices=TRAJECTORY_TYPES),
    ParamSpec('sine.amplitude', list(SineReference.amplitude), 'amplitude [rad]'),
    ParamSpec('sine.frequency', list(SineReference.frequency), 'frequency [rad/s]'),
    ParamSpec('sine.phase', list(SineReference.phase), 'phase [rad]'),
    ParamSpec('sine.offset', list(SineReference.offset), 'offset [rad]'),
    ParamSpec('quintic.start', list(QuinticReference.start), 'start position [rad]'),
    ParamSpec('quintic.goal', list(QuinticReference.goal), 'goal position [rad]'),
    ParamSpec('quintic.t0', QuinticReference.t0, 'start time [s]'),
    from_field('quintic.duration', QuinticReference, description='move time [s]'),
    from_field('waypoints.times', WaypointReference, description='waypoint times [s]',
               default=[0.0, 1.0]),
    ParamSpec('waypoints.positions', [0.0, 0.0, 0.0, 0.0],
              'waypoint positions, row-major (one row of joint values per time) [rad]'),
    ParamSpec('waypoints.velocities', [0.0], 'waypoint velocities like positions, '
              'or [0.0] to stop at every waypoint [rad/s]'),
]

DISTURBANCE = COMMON + SOURCE + [
    ParamSpec('publish_tip', False, 'also publish the tip force as a WrenchStamped',
              read_only=True),
] + _disturbance_specs('torque', 'N m') + _disturbance_specs('tip', 'N')

CONTROLLER = COMMON + [
    ParamSpec('type', ControllerConfig.kind, f'the law: {describe_laws()}',
              read_only=True, choices=CONTROLLER_TYPES),
    # One spec per gain of each law of the controller registry, in its order.
    *[_gain(name, law.gains, gain) for name, law in LAWS.items() for gain, _ in law.params],
    from_field('model.mass_scale', UrdfArm, description='controller model masses and '
               'inertias x this (1 = exact model; also of a model.urdf arm)', read_only=True),
    *_urdf_specs('model'),
    ParamSpec('gravity_compensation', ControllerConfig.gravity_compensation,
              'include g(q) in the law; false for drivers that compensate gravity',
              read_only=True),
    from_field('torque_limit', ControllerConfig, description='per-joint saturation [N m] '
               "(unset: the effort limits of the arm's URDF, model.urdf's for the modelled "
               "joints, else urdf/twolink.urdf's)", read_only=True, default=None,
               kind='double_array'),
    ParamSpec('command_format', 'float64_multi_array', 'float64_multi_array (ros2_control '
              'effort/forward command controller, order of joints) or joint_state '
              '(names and efforts)', read_only=True, choices=COMMAND_FORMATS),
    _safety('state_timeout', 'realtime: joint_states older than this [s] -> safe command'),
    _safety('reference_timeout', 'realtime: reference older than this [s] -> safe command'),
    from_field('safety.safe_mode', SafetyConfig, description='safe command: zero, gravity '
               '(hold g(q)) or damping (g(q) - d dq)'),
    _safety('safe_damping', 'damping of the safe command [N m s/rad]'),
    _safety('max_reference_jump', 'reject a reference moving more than this between '
            'messages [rad]'),
    _safety('max_future_stamp', 'realtime: reject stamps further ahead of our clock than '
            'this [s]'),
    _safety('max_stamp_age', 'realtime: reject joint_states stamped, and references '
            'ending, longer ago than this [s]'),
    _safety('reacquire_samples', 'realtime: take a reference or joint_states that jumped '
            '(or a reference resumed after a gap) once this many messages in a row '
            'continue each other'),
    _safety('max_torque_step', 'realtime: every command of the law moves from the last '
            'one sent by at most this per joint [N m] (control resuming ramps in)'),
    _safety('state_jump_margin', 'realtime: reject a joint state whose position moved '
            'from the last accepted one by more than 2 x its larger measured |velocity| x '
            'the stamp interval + this [rad] (quantisation, noise, a filtered velocity)'),
] + _arm_specs('model', 'controller model', read_only=True)

# The recorder and the player (twolink_ros/ros/recorder_node.py, player_node.py).
RECORDER = [
    ParamSpec('bag', '', "output bag folder ('' = rosbag2_<date>-<time>)", read_only=True),
    ParamSpec('storage', 'mcap', 'storage plugin: mcap or sqlite3', read_only=True,
              choices=STORAGES),
    ParamSpec('topics', list(TYPES), 'topics to record (relative names resolve in the '
              'namespace)', read_only=True),
    ParamSpec('overwrite', False, 'replace an existing bag folder', read_only=True),
    ParamSpec('mode', 'lockstep', 'lockstep or realtime: default durability of the graph '
              'topics', read_only=True, choices=MODES),
    # bag.writer.FLUSH_INTERVAL (test_validation checks)
    ParamSpec('flush_interval', 0.05, '[s] longest time written messages stay unflushed '
              '(0: always)', read_only=True, minimum=0.0, maximum=60.0),
]

PLAYER = [
    ParamSpec('bag', '', 'bag folder to play', read_only=True),
    ParamSpec('rate', 1.0, 'speed factor (2.0 = twice as fast)', read_only=True,
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('topics', None, 'topics to play (unset: all)', read_only=True,
              kind='string_array'),
    ParamSpec('start_offset', 0.0, '[s] skip this much of the start of the bag',
              read_only=True, minimum=0.0),
    ParamSpec('loop', False, 'play again from the start when done', read_only=True),
    ParamSpec('clock', True, "also play the bag's /clock when topics does not list it",
              read_only=True),
    ParamSpec('delay', 0.0, '[s] pause before the first message', read_only=True,
              minimum=0.0),
    ParamSpec('wait_for_subscribers', 0.0, '[s] wait up to this long for a subscriber on '
              'every topic', read_only=True, minimum=0.0),
]

# The nodes of a scenario (`twolink sim` builds one from their sections) ...
SCHEMAS: Dict[str, List[ParamSpec]] = {
    'plant': PLANT, 'trajectory': TRAJECTORY, 'disturbance': DISTURBANCE,
    'controller': CONTROLLER,
}
# ... and every node of the package: the node sections a params file may have.
NODE_SCHEMAS: Dict[str, List[ParamSpec]] = {**SCHEMAS, 'recorder': RECORDER, 'player': PLAYER}


def ros_builtin(name: str) -> bool:
    """Tell whether ``name`` is a parameter every rclpy node owns (a file may set it)."""
    return name in ('use_sim_time', 'start_type_description_service') or name.startswith(
        'qos_overrides.')


def did_you_mean(name: str, known, words: bool = False) -> str:
    """
    Return `` (did you mean X?)`` for the closest of ``known``, or ''.

    With ``words`` (parameter names), a known name that ends ``name`` as whole words
    (``control_rate`` -> ``rate``) beats a spelling that is merely close
    (``clock_rate``). Not for node sections: ``forward_position_controller`` is
    ros2_control's, not a misspelt ``controller``.
    """
    head, dot, last = name.rpartition('.')
    parts = last.split('_') if words else []
    for i in range(1, len(parts)):
        tail = head + dot + '_'.join(parts[i:])
        if tail in known:
            return f' (did you mean {tail}?)'
    close = difflib.get_close_matches(name, sorted(known), n=1, cutoff=0.6)
    return f' (did you mean {close[0]}?)' if close else ''


def with_defaults(schema: List[ParamSpec], values: Dict[str, Any], section: str,
                  strict: bool = True) -> Dict[str, Any]:
    """Merge ``values`` over the schema defaults; unknown names are an error if strict."""
    known = {spec.name: spec for spec in schema}
    if strict:
        unknown = sorted(name for name in set(values) - set(known) if not ros_builtin(name))
        if unknown:
            raise ConfigError(f'{section}.{unknown[0]}: unknown parameter'
                              f'{did_you_mean(unknown[0], known, words=True)}')
    merged = {name: spec.default for name, spec in known.items()}
    merged.update({k: check(known[k], v, section) for k, v in values.items() if k in known})
    return merged


def check(spec: ParamSpec, value: Any, section: str) -> Any:
    """
    ``value`` if it has the ROS type of the spec and lies in its range and choices.

    The same checks the nodes' parameter descriptors make, so a file the offline
    simulation accepts is accepted by the graph too. As ROS does, a double takes an
    integer (YAML ``10``), an integer does not take a double (``10.0``).
    """
    name = f'{section}.{spec.name}'
    kind = spec.kind
    if value is None and spec.default is None:
        return None  # declared without a value (unset)
    if kind == 'bool':
        return boolean(name, value)
    if kind == 'string':
        if not isinstance(value, str):
            hint = (' (YAML on/off/yes/no/y/n are bools: quote the word)'
                    if isinstance(value, bool) else '')
            raise ConfigError(f'{name}: expected a string, got {value!r}{hint}')
        return spec.bounds.check(name, value) if spec.choices else value
    if spec.one_for_all and (not isinstance(value, (list, tuple)) or len(value) == 1):
        # One number for every joint, named without an index.
        number = finite(name, value[0] if isinstance(value, (list, tuple)) else value)
        spec.bounds.check(name, number)
        return [number]
    if kind.endswith('_array'):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f'{name}: expected a list, got {value!r}')
        if kind == 'string_array':
            if not all(isinstance(v, str) for v in value):
                raise ConfigError(f'{name}: expected a list of strings, got {value!r}')
            return list(value)
        items = [finite(f'{name}[{i}]', v) for i, v in enumerate(value)]
        for i, v in enumerate(items):
            spec.bounds.check(f'{name}[{i}]', v)
        return items
    if kind == 'integer':
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f'{name}: expected an integer (ROS type INTEGER: no decimal '
                              f'point), got {value!r}')
        number = value
    else:
        number = finite(name, value)
    spec.bounds.check(name, number)
    return number
