"""
One validation of the configuration, the same in `twolink sim`, `twolink run` and the nodes.

The params file is read as rcl reads it (checked against rcl itself, in process), every
section and key must be known, every value is checked by the same validator offline
and by each node before rclpy.init, and parameters keep their declared ROS types.
"""

from dataclasses import replace
import math
from pathlib import Path
import subprocess

from graph_support import PAPER
import pytest
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from support import answer, BIN, ROOT, spin_until
from test_config import node, write
from twolink_ros.core import builders
from twolink_ros.core import params as schema
from twolink_ros.core.config import require_finite_run
from twolink_ros.core.disturbances import Pulse
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.model import UrdfArm
from twolink_ros.core.references import WaypointReference
from twolink_ros.formats.params_file import (load_scenario, merge_sections, node_values,
                                             parse_params_text, rcl_scalar, read_params_files)
from twolink_ros.ros.arguments import check_node_arguments

REAL_ARM = ROOT / 'config' / 'real_arm.yaml'


# --- sections and keys ---------------------------------------------------------------------

@pytest.mark.parametrize('section', ['contoller', '/**/contoller', '/arm/contoller'])
def test_misspelt_node_section_refused(tmp_path, section):
    """A section for no node of the package is an error, with the closest node name."""
    path = write(tmp_path, node(section, 'type: absmc'))
    with pytest.raises(ConfigError, match=r'contoller: unknown node section \(did you mean '
                                          r'controller\?\)') as err:
        load_scenario(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize('section', ['robot_state_publisher', '/**/joint_state_broadcaster',
                                     'forward_position_controller'])
def test_other_nodes_sections_are_left_to_them(tmp_path, section):
    """One params file for the whole robot: another node's section is not ours to refuse."""
    path = write(tmp_path, PAPER.read_text() + node(section, 'publish_frequency: 50.0'))
    assert load_scenario(path).controller.kind == 'absmc'
    check_node_arguments(['controller', '--ros-args', '--params-file', str(path)],
                         'controller')


@pytest.mark.parametrize('section, key, hint', [
    ('controller', 'absmc:\n  k3: 1.0', 'absmc.k2'),
    ('/**/plant', 'duraton: 3.0', 'duration'),
    ('trajectory', 'points_per_mesage: 100', 'points_per_message'),
    ('recorder', 'topcs: [joint_states]', 'topics'),
    ('player', 'rat: 2.0', 'rate'),
    ('/**/plant', 'control_rate: 1000.0', 'rate'),  # its words, not clock_rate's spelling
    ('plant', 'clock_rat: 100.0', 'clock_rate'),
])
def test_misspelt_key_refused_with_did_you_mean(tmp_path, section, key, hint):
    """A key no node of the section declares is an error naming the closest key."""
    with pytest.raises(ConfigError, match=rf'unknown parameter \(did you mean {hint}\?\)'):
        load_scenario(write(tmp_path, node(section, key)))


def test_wildcard_keys_need_one_node_that_declares_them(tmp_path):
    """In /** a key any node declares is fine (ROS ignores it elsewhere); a typo is not."""
    good = node('/**', 'points_per_message: 100\nuse_sim_time: true\nrate: 500.0')
    nodes = read_params_files(write(tmp_path, good))
    assert nodes['trajectory']['points_per_message'] == 100
    assert 'points_per_message' not in nodes['plant']
    assert nodes['recorder'] == {'use_sim_time': True}
    with pytest.raises(ConfigError, match=r'points_per_mesage: unknown parameter, no node '
                                          r'declares it \(did you mean points_per_message'):
        load_scenario(write(tmp_path, node('/**', 'points_per_mesage: 100'), 'b.yaml'))


@pytest.mark.parametrize('text', [
    node('/**/plant', 'duration: 3.0'),
    node('/plant', 'duration: 3.0'),
    node('plant', 'duration: 3.0'),
    'ns:\n  plant:\n    ros__parameters:\n      duration: 3.0\n',
    node('/**/*', 'duration: 3.0'),
    node('"**"', 'duration: 3.0'),
    node('/**/**', 'duration: 3.0'),
])
def test_section_forms_rcl_accepts(tmp_path, text):
    """Every node-name form rcl accepts for a root-namespace plant applies offline too."""
    path = write(tmp_path, text)
    if text.startswith('ns:'):
        # /ns/plant: known and checked, but not the root-namespace node.
        assert load_scenario(path).duration == 20.0
        assert node_values(read_sections(path), 'plant', namespace='/ns')['duration'] == 3.0
    else:
        assert load_scenario(path).duration == 3.0


def read_sections(path):
    """Merge the sections of one file as rcl does."""
    return merge_sections(parse_params_text(Path(path).read_text(), str(path)))


@pytest.mark.parametrize('section', ['/a*/plant', 'pl-ant', '/1x/plant', '/arm//plant'])
def test_section_forms_rcl_refuses(tmp_path, section, rcl_parse):
    """A node name rcl refuses is refused offline too (and rcl does refuse it)."""
    path = write(tmp_path, node(section, 'duration: 3.0'))
    with pytest.raises(ConfigError, match='not a node name rcl accepts'):
        load_scenario(path)
    with pytest.raises(Exception, match='parse'):
        rcl_parse(path)


@pytest.mark.parametrize('config', sorted((ROOT / 'config').glob('*.yaml')),
                         ids=lambda p: p.name)
def test_shipped_configs_apply_in_any_namespace(config):
    """Every shipped config has only /** and /**/<node> sections: the same in any namespace."""
    sections = [name for name, _ in parse_params_text(config.read_text(), str(config))]
    assert all(name == '/**' or name.startswith('/**/') for name in sections), sections
    for name in schema.NODE_SCHEMAS:
        args = ['x', '--ros-args', '--params-file', str(config)]
        if name == 'plant' and config.name == 'panda_real_arm.yaml':
            # The paper arm's plant (no arm.urdf) is refused a 7-joint file, in one line.
            with pytest.raises(ConfigError, match=r'^joints: expected 2 names \(an arm of 2 '
                                                  r'joints\), got 7$'):
                check_node_arguments(args, name)
            continue
        root = check_node_arguments(args, name)
        assert check_node_arguments(args + ['-r', '__ns:=/arm/left'], name) == root, name


# --- values checked in one place ------------------------------------------------------------

@pytest.mark.parametrize('body, field', [
    ('safety:\n  state_timeout: 0.0', r'controller\.safety\.state_timeout: must be > 0'),
    ('safety:\n  safe_mode: brake', r'controller\.safety\.safe_mode: must be one of'),
    ('safety:\n  safe_mode: off', r'safe_mode: expected a string, got False \(YAML on/off'),
    ('safety:\n  max_reference_jump: -1.0', r'controller\.safety\.max_reference_jump'),
    ('command_format: json', r'controller\.command_format: must be one of'),
    ('torque_limit: [2.0, 0.0]', r'controller\.torque_limit\[1\]: must be > 0'),
])
def test_controller_only_values_checked_offline(tmp_path, body, field):
    """Values only the node uses (safety.*, command_format) are checked by sim too."""
    with pytest.raises(ConfigError, match=field):
        load_scenario(write(tmp_path, node('controller', body)))


@pytest.mark.parametrize('section, body, field', [
    ('recorder', 'storage: zip', r'recorder\.storage: must be one of'),
    ('recorder', 'flush_interval: 100.0', r'recorder\.flush_interval: must be >= 0, <= 60'),
    ('player', 'rate: 0.0', r'player\.rate: must be > 0'),
    ('player', 'topics: [1, 2]', r'player\.topics: expected a list of strings'),
])
def test_recorder_and_player_sections_checked(tmp_path, section, body, field):
    """The recorder's and player's sections are validated with their schema."""
    with pytest.raises(ConfigError, match=field):
        load_scenario(write(tmp_path, node(section, body)))


def test_choices_live_in_the_schema():
    """Each string with a fixed set of values lists them in its ParamSpec."""
    from twolink_ros.bag.writer import FLUSH_INTERVAL, STORAGES
    from twolink_ros.core.safety import SAFE_MODES
    specs = {(sec, s.name): s for sec, ss in schema.NODE_SCHEMAS.items() for s in ss}
    assert specs['plant', 'mode'].choices == ('lockstep', 'realtime')
    assert specs['recorder', 'mode'].choices == ('lockstep', 'realtime')
    assert specs['trajectory', 'type'].choices == ('sine', 'quintic', 'waypoints')
    assert set(specs['controller', 'type'].choices) == {'absmc', 'computed_torque', 'smc',
                                                        'pd_gravity', 'stsmc'}
    assert specs['controller', 'safety.safe_mode'].choices == SAFE_MODES
    assert specs['controller', 'command_format'].choices == ('float64_multi_array',
                                                             'joint_state')
    assert set(specs['recorder', 'storage'].choices) == set(STORAGES)
    assert specs['recorder', 'flush_interval'].default == FLUSH_INTERVAL


@pytest.mark.parametrize('value', ['-5.0', '.nan', '.inf', '-.inf', 'nan', 'inf'])
def test_duration_refused_everywhere_naming_plant_duration(tmp_path, value):
    """A negative or non-finite run length is refused naming plant.duration."""
    with pytest.raises(ConfigError, match=r'plant\.duration'):
        load_scenario(write(tmp_path, node('plant', f'duration: {value}')))
    with pytest.raises(ConfigError, match=r'plant\.duration'):
        check_node_arguments(['plant', '--ros-args', '-p', f'duration:={value}'], 'plant')


def test_duration_zero_means_until_stopped(tmp_path):
    """0 is a valid graph run (until stopped); an offline run refuses it in one line."""
    scenario = load_scenario(write(tmp_path, node('plant', 'duration: 0.0')))
    assert scenario.duration == 0.0
    check_node_arguments(['plant', '--ros-args', '-p', 'duration:=0.0'], 'plant')
    with pytest.raises(ConfigError, match=r'plant\.duration: an offline run needs a '
                                          r'duration > 0 s, got 0'):
        require_finite_run(scenario)
    assert require_finite_run(load_scenario(PAPER)).duration == 20.0


# --- each bound written once: the field's, enforced by the schema and the dataclass ----------

# Dataclasses with a field that has no default: an instance to change one field of.
EXAMPLES = {UrdfArm: UrdfArm('urdf/twolink.urdf', None),
            WaypointReference: WaypointReference([0.0, 1.0], [[0.0, 0.0], [0.0, 0.0]])}
NUMBERS = ('integer', 'double', 'double_array')


def _probes(spec):
    """
    Return (values just outside the bounds, other values to probe) of a number parameter.

    The others are at (or just inside) each bound, and a few far from any bound, where a
    second bound written elsewhere would show.
    """
    b, whole = spec.bounds, spec.kind == 'integer'
    outside, others = [], [-10 ** 6, -1, 0, 1, 10 ** 6]
    if b.minimum is not None:
        low = b.minimum
        outside.append(low if b.exclusive else low - 1 if whole else
                       math.nextafter(low, -math.inf))
        others.append(low + 1 if whole and b.exclusive else low if not b.exclusive else
                      math.nextafter(low, math.inf))
    if b.maximum is not None:
        outside.append(b.maximum + 1 if whole else math.nextafter(b.maximum, math.inf))
        others.append(b.maximum)
    if not whole:
        others = [float(v) for v in others]
    return outside, others


def _spec_value(spec, number):
    """Return ``number`` as a value of the spec; of a list, its first element."""
    if spec.kind != 'double_array':
        return number
    return [float(number)] + (spec.default[1:] if spec.default else [float(number)])


def _refusal(build):
    """Return (name, reason) of the ConfigError ``build()`` raises, or None."""
    try:
        build()
    except ConfigError as err:
        name, _, reason = str(err).partition(': ')
        return name, reason
    return None


def _by_the_dataclass(spec, value):
    owner, attr = spec.source
    example = EXAMPLES.get(owner) or owner()
    return _refusal(lambda: replace(example, **{attr: value}))


def _by_the_builders(section, spec, value):
    """Run the node's builders on its defaults and ``value``, without the schema's check."""
    values = {s.name: s.default for s in schema.NODE_SCHEMAS[section]}
    kind = spec.name.partition('.')[0]
    if 'type' in values and kind in schema.TRAJECTORY_TYPES + schema.CONTROLLER_TYPES:
        values['type'] = kind  # the builders build only the selected one
    return _refusal(lambda: builders.NODE_CHECKS[section]({**values, spec.name: value}))


def _names(refusal, spec) -> bool:
    """Tell whether a refusal names the parameter of ``spec`` (``x.width[0]`` or ``width``)."""
    last = spec.name.rpartition('.')[2]
    return refusal is not None and refusal[0].partition('[')[0].rpartition('.')[2] == last


NUMBER_SPECS = [(section, spec) for section, specs in schema.NODE_SCHEMAS.items()
                for spec in specs if spec.kind in ('integer', 'double', 'double_array')
                and (spec.source is not None or section in builders.NODE_CHECKS)]


@pytest.mark.parametrize('section, spec', NUMBER_SPECS,
                         ids=[f'{s}.{p.name}' for s, p in NUMBER_SPECS])
def test_a_bound_is_written_once_and_both_paths_enforce_it(section, spec):
    """
    A parameter's bounds are enforced alike by the schema's ``check`` and its dataclass.

    A value just outside them is refused by ``check`` and, if a config dataclass holds
    the parameter, by that dataclass, in the same words naming the same field; the bound
    itself (or the first value inside) and values far from it get the same verdict from
    both. A parameter no dataclass holds (``wait_for_subscribers``) is bounded by the
    schema alone: the node's builders refuse no value of it with a bound of their own.
    So a second bound written anywhere, in a ParamSpec or a ``__post_init__``, fails
    here. Regressions: the plant took rate 0.5 Hz and 30 kHz, 2000 substeps and a
    latency of 2000 periods, which the schema refused, and a waypoint time below 0 was
    refused by the reference alone (as ``reference.times[0]``, without its node).
    """
    outside, others = _probes(spec)
    for number in outside + others:
        value = _spec_value(spec, number)
        by_check = _refusal(lambda: schema.check(spec, value, section))
        if number in outside:
            assert by_check is not None, (number, 'taken by check')
        if spec.source is not None:
            by_field = _by_the_dataclass(spec, value)
            if by_check is None:  # (a rule across fields, e.g. times increase, may name it)
                assert not (_names(by_field, spec) and by_field[1].startswith('must be')), (
                    value, by_field)
            else:
                assert _names(by_field, spec) and by_field[1] == by_check[1], (
                    value, by_check, by_field)
        else:
            by_builders = _by_the_builders(section, spec, value)
            assert not (_names(by_builders, spec) and (
                by_check is not None or by_builders[1].startswith('must be'))), (
                f'{section}.{spec.name} = {value!r}: schema {by_check}, builders '
                f'{by_builders}: give the field the bound (bounded) and take the spec '
                'from it (from_field)')


def test_a_spec_of_a_field_cannot_have_bounds_of_its_own():
    """The bounds of a field's parameter are written on the field only."""
    with pytest.raises(ValueError, match=r'pulse\.width: its bounds are those of Pulse\.width'):
        schema.ParamSpec('pulse.width', 0.1, 'pulse width [s]', minimum=0.5,
                         source=(Pulse, 'width'))


def test_a_bound_at_an_inclusive_minimum_is_taken_by_the_node():
    """
    A value at an inclusive minimum is accepted by the node's own checks.

    The declared range (``ros2 param describe``) must not admit a value the node
    refuses. Regression: the arm's masses showed minimum 0 and were refused at 0.
    """
    refused = []
    for section, specs in schema.NODE_SCHEMAS.items():
        for spec in specs:
            if spec.minimum is None or spec.exclusive_minimum:
                continue
            value = spec.minimum if spec.kind != 'double_array' else [spec.minimum] * 2
            value = float(value) if spec.kind == 'double' else value
            try:
                builders.validate_node(section, {spec.name: value})
            except ConfigError as err:
                # A bound across parameters (rate 1 Hz makes the default k2 certainly
                # unstable, core/stability.py) names the other parameter: not this one's.
                if str(err).startswith(f'{section}.{spec.name}'):
                    refused.append(f'{section}.{spec.name}={value!r}: {err}')
    assert not refused, 'minimum refused: ' + '; '.join(refused)


# --- rcl's reading of YAML ------------------------------------------------------------------

SCALARS = ['1e300', '1E-3', '.inf', '-.Inf', '.NaN', 'inf', 'nan', 'Infinity', '1.', '.5',
           '+5', '-0', '010', '08', '0x1F', '0x1p3', '1_000', '1e400', '1e-310', '0e5',
           '99999999999999999999', '9223372036854775807', 'yes', 'No', 'on', 'OFF', 'y',
           'true', 'null', '~', '"5"', "'1e3'", '12e03', '1:20', '0b101', '2001-12-14']


@pytest.fixture
def rcl_parse():
    """Return a function: params file -> {name: (ParameterType, value)} as rclpy gets it."""
    contexts = []

    def parse(paths, name='plant', namespace=''):
        context = rclpy.Context()
        contexts.append(context)
        args = ['x', '--ros-args']
        for path in paths if isinstance(paths, list) else [paths]:
            args += ['--params-file', str(path)]
        rclpy.init(args=args, context=context)
        n = Node(name, namespace=namespace, context=context)
        # Declared dynamically: each keeps the type rcl parsed.
        names = sorted(n._parameter_overrides)
        for p in names:
            n.declare_parameter(p, None, ParameterDescriptor(dynamic_typing=True))
        result = {p: n.get_parameter(p).get_parameter_value() for p in names}
        n.destroy_node()
        return result

    yield parse
    for context in contexts:
        rclpy.try_shutdown(context=context)


def _typed(value):
    kind = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
            float: ParameterType.PARAMETER_DOUBLE}.get(type(value),
                                                       ParameterType.PARAMETER_STRING)
    return kind, value


def _ros_value(msg):
    kind = msg.type
    value = {ParameterType.PARAMETER_BOOL: msg.bool_value,
             ParameterType.PARAMETER_INTEGER: msg.integer_value,
             ParameterType.PARAMETER_DOUBLE: msg.double_value,
             ParameterType.PARAMETER_STRING: msg.string_value}[kind]
    return kind, value


def _same(a, b):
    return a[0] == b[0] and (a[1] == b[1] or (isinstance(a[1], float) and math.isnan(a[1])
                                              and math.isnan(b[1])))


def test_scalars_read_as_rcl_reads_them(tmp_path, rcl_parse):
    """Every scalar form has the type and value rcl_yaml_param_parser gives it."""
    body = ''.join(f'p{i}: {text}\n' for i, text in enumerate(SCALARS))
    path = write(tmp_path, node('plant', body))
    ours = parse_params_text(path.read_text(), str(path))[0][1]
    theirs = rcl_parse(path)
    differ = [f'{SCALARS[i]}: ours {_typed(ours[f"p{i}"])}, rcl {_ros_value(theirs[f"p{i}"])}'
              for i in range(len(SCALARS))
              if not _same(_typed(ours[f'p{i}']), _ros_value(theirs[f'p{i}']))]
    assert not differ, differ
    assert rcl_scalar('1e300') == 1e300 and rcl_scalar('1e300', quoted=True) == '1e300'


def test_precedence_as_rcl(tmp_path, rcl_parse):
    """Sections and files apply in rcl's order: a name keeps its first place, later values win."""
    first = write(tmp_path, node('plant', 'duration: 1.0\nsubsteps: 1')
                  + node('/**/plant', 'duration: 2.0\nclock_rate: 2.0')
                  + node('/**', 'duration: 3.0\nsubsteps: 3\ninput_timeout: 3.0')
                  + node('/arm/plant', 'command_timeout: 4.0')
                  + 'arm:\n  plant:\n    ros__parameters:\n      substeps: 5\n', 'first.yaml')
    second = write(tmp_path, node('/**', 'substeps: 6') + node('/**/*', 'clock_rate: 7.0'),
                   'second.yaml')
    merged = merge_sections(*(parse_params_text(p.read_text(), str(p)) for p in (first, second)))
    for namespace in ('/', '/arm'):
        theirs = rcl_parse([first, second], namespace=namespace)
        assert {k: _ros_value(v)[1] for k, v in theirs.items()} == node_values(
            merged, 'plant', namespace=namespace), namespace


def test_mixed_list_refused_as_rcl_refuses(tmp_path, rcl_parse):
    """A list of integers and doubles is refused by rcl, and so by every reader here."""
    path = write(tmp_path, node('controller', 'absmc:\n  lam: [5, 5.5]'))
    with pytest.raises(ConfigError, match=r'controller\.absmc\.lam: \[5, 5\.5\] mixes doubles '
                                          r'and integers'):
        load_scenario(path)
    with pytest.raises(Exception, match='Sequence should be of same type'):
        rcl_parse(path, 'controller')


def test_k2_1e300_the_same_offline_and_in_the_node_checks(tmp_path):
    """1e300 is a double for rcl; it is a valid (finite) k2 offline and for the node."""
    path = write(tmp_path, node('/**/controller', 'absmc:\n  k2: 1e300'))
    assert load_scenario(PAPER, path).controller.law_gains['absmc'].k2 == (1e300, 1e300)
    values = check_node_arguments(['c', '--ros-args', '--params-file', str(PAPER),
                                   '--params-file', str(path)], 'controller')
    assert values['absmc.k2'] == [1e300]  # k2 is per joint: one number is every joint's
    # strtod overflows: rcl keeps the text, a string.
    with pytest.raises(ConfigError, match=r"absmc\.k2: expected a number, got '1e400'"):
        load_scenario(write(tmp_path, node('controller', 'absmc:\n  k2: 1e400'), 'inf.yaml'))


# --- files that are not params files -------------------------------------------------------

def bad_files(tmp_path):
    """Return {case: path} of files that are not params files."""
    binary = tmp_path / 'binary.yaml'
    binary.write_bytes(bytes(range(256)) * 4)
    nul = tmp_path / 'nul.yaml'
    nul.write_bytes(b'plant:\n  ros__parameters:\n    a: 1\x00\n')
    loop = tmp_path / 'loop.yaml'
    loop.symlink_to(loop)
    return {
        'binary': binary, 'nul': nul, 'missing': tmp_path / 'missing.yaml',
        'unreadable': loop, 'directory': tmp_path, 'device': Path('/dev/zero'),
        'broken': write(tmp_path, 'plant:\n  ros__parameters: [unclosed\n', 'broken.yaml'),
        'empty': write(tmp_path, '', 'empty.yaml'),
        'tab': write(tmp_path, 'plant:\n\tros__parameters: {}\n', 'tab.yaml'),
        'shape': write(tmp_path, 'plant:\n  duration: 3.0\n', 'shape.yaml'),
        'alias': write(tmp_path, node('plant', 'a: &x 1.0\nb: *x'), 'alias.yaml'),
        'empty value': write(tmp_path, node('plant', 'duration:'), 'novalue.yaml'),
        'empty list': write(tmp_path, node('plant', 'tip_force: []'), 'nolist.yaml'),
    }


def test_bad_files_one_config_error_naming_the_file(tmp_path):
    """Each bad file is a ConfigError naming it, for sim (load_scenario) and the nodes."""
    for case, path in bad_files(tmp_path).items():
        for check in (lambda: load_scenario(path),
                      lambda: check_node_arguments(['x', '--ros-args', '--params-file',
                                                    str(path)], 'controller')):
            with pytest.raises(ConfigError) as err:
                check()
            assert str(path) in str(err.value) and '\n' not in str(err.value), case


def _one_line_exit_2(proc, timeout=60.0):
    out, _ = proc.communicate(timeout=timeout)
    lines = out.strip().splitlines()
    return proc.returncode, lines


def test_twolink_sim_bad_file_one_line_exit_2(tmp_path):
    """`twolink sim` on a binary, missing or broken file: one line naming it, exit 2."""
    files = bad_files(tmp_path)
    for case in ('binary', 'missing', 'broken', 'directory', 'unreadable'):
        path = files[case]
        proc = subprocess.run([str(BIN / 'twolink'), 'sim', str(path)], cwd=ROOT,
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, (case, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and str(path) in lines[0], (case, proc.stderr)


@pytest.mark.parametrize('body, text', [
    (node('/**/plant', 'duration: 0.0'), 'plant.duration: an offline run needs a duration > 0'),
    (node('contoller', 'type: smc'), 'contoller: unknown node section (did you mean controller?)'),
    (node('controller', 'safety:\n  safe_mode: brake'), 'controller.safety.safe_mode'),
])
def test_twolink_sim_bad_config_one_line_exit_2(tmp_path, body, text):
    """`twolink sim` refuses what a node refuses, and a run without end, in one line."""
    path = write(tmp_path, PAPER.read_text() + body, 'config.yaml')
    proc = subprocess.run([str(BIN / 'twolink'), 'sim', str(path), '--out', str(tmp_path)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and text in lines[0], proc.stderr


def test_rclpy_builtins_allowed(tmp_path):
    """Parameters every rclpy node owns may be set in any section."""
    path = write(tmp_path, node('/**/controller', 'use_sim_time: true\n'
                                'qos_overrides:\n  /joint_states:\n    subscription:\n'
                                '      reliability: best_effort\n'
                                'start_type_description_service: false'))
    assert load_scenario(PAPER, path).controller.kind == 'absmc'
    values = read_params_files(path)['controller']
    assert values['qos_overrides./joint_states.subscription.reliability'] == 'best_effort'


NODE_CASES = [
    ('missing', lambda d: ['--params-file', str(d / 'missing.yaml')], 'missing.yaml'),
    ('binary', lambda d: ['--params-file', str(bad_files(d)['binary'])], 'binary.yaml'),
    ('broken', lambda d: ['--params-file', str(d / 'broken.yaml')], 'not valid YAML'),
    ('directory', lambda d: ['--params-file', str(d)], 'a directory'),
    ('section', lambda d: ['--params-file', str(write(d, node('contoller', 'type: smc'),
                                                      's.yaml'))], 'did you mean controller'),
    ('key', lambda d: ['--params-file', str(write(d, node('/**/controller', 'absmc:\n  k3: 1.0'),
                                                  'k.yaml'))], 'did you mean absmc.k2'),
    ('range in file', lambda d: ['--params-file', str(PAPER), '--params-file',
                                 str(write(d, node('controller', 'absmc:\n  k2: 0.0'),
                                           'r.yaml'))], r'absmc.k2: must be > 0, got 0.0'),
    ('range -p', lambda d: ['-p', 'safety.state_timeout:=-1.0'], 'safety.state_timeout'),
    ('choice -p', lambda d: ['-p', 'command_format:=json'], 'command_format'),
    ('type -p', lambda d: ['-p', 'gravity_compensation:=maybe'], 'gravity_compensation'),
    ('mixed list -p', lambda d: ['-p', 'absmc.lam:=[5, 5.5]'], 'mixes doubles and integers'),
    ('renamed', lambda d: ['-r', '__node:=arm_controller', '--params-file',
                           str(write(d, node('arm_controller', 'absmc:\n  k2: -1.0'),
                                     'n.yaml'))], r'absmc.k2: must be > 0'),
]


@pytest.mark.parametrize('case, args, text', NODE_CASES, ids=[c[0] for c in NODE_CASES])
def test_single_node_bad_input_one_line_exit_2(tmp_path, processes, case, args, text):
    """`controller --ros-args ...` with bad input: one line naming the cause, exit 2."""
    write(tmp_path, 'controller:\n  ros__parameters: [unclosed\n', 'broken.yaml')
    proc = processes.start(['controller', '--ros-args', *args(tmp_path)])
    code, lines = _one_line_exit_2(proc)
    assert code == 2 and len(lines) == 1, (case, lines)
    assert lines[0].startswith('error: ') and text in lines[0], (case, lines)


def test_plant_duration_out_of_range_one_line_exit_2(processes):
    """The plant with a negative run length: one line naming plant.duration, exit 2."""
    proc = processes.start(['plant', '--ros-args', '-p', 'duration:=-5.0'])
    code, lines = _one_line_exit_2(proc)
    assert code == 2 and len(lines) == 1 and 'plant.duration' in lines[0], lines


def test_plant_alone_names_its_own_rate_from_a_wildcard_section(tmp_path, processes):
    """`/**: rate: 0` reaches every node: the plant started alone names plant.rate."""
    path = write(tmp_path, node('/**', 'rate: 0.0'))
    proc = processes.start(['plant', '--ros-args', '--params-file', str(path)])
    code, lines = _one_line_exit_2(proc)
    assert code == 2 and lines == ['error: plant.rate: must be >= 1, <= 20000, got 0.0'], lines


def test_node_arguments_follow_remaps():
    """check_node_arguments applies __node, __ns and node-prefixed -p as rcl does."""
    ok = check_node_arguments(['x', '--ros-args', '-p', 'controller:absmc.k2:=5.0',
                               '-p', 'plant:duration:=3.0'], 'controller')
    assert ok['absmc.k2'] == [5.0]
    with pytest.raises(ConfigError, match=r'contoller: unknown node section \(did you mean'):
        check_node_arguments(['x', '--ros-args', '-p', 'contoller:absmc.k2:=5.0'],
                             'controller')
    with pytest.raises(ConfigError, match=r'absmc\.k2: must be > 0'):
        check_node_arguments(['x', '--ros-args', '-r', '__node:=c2', '-p',
                              'c2:absmc.k2:=-1.0'], 'controller')
    values = check_node_arguments(['x', '--ros-args', '-r', '__ns:=/arm', '--params-file',
                                   str(PAPER)], 'trajectory')
    assert values['points_per_message'] == 100
    # Arguments outside --ros-args are the program's, not rcl's.
    assert check_node_arguments(['x', '-p', 'absmc.k2:=-1', '--ros-args', '--'],
                                'controller')['absmc.k2'] == [10.0]


# --- over DDS: namespaces and parameter types ------------------------------------------------

class _Client(Node):
    def __init__(self, context):
        super().__init__('test_validation_client', context=context)
        self.executor_ = SingleThreadedExecutor(context=context)
        self.executor_.add_node(self)

    def call(self, ask):
        return answer(self.executor_, ask)

    def client(self, name, timeout=30.0):
        client = AsyncParameterClient(self, name)
        assert spin_until(self.executor_, client.services_are_ready, timeout), name
        return client


EXPECTED_IN_NAMESPACE = {
    'plant': {'clock_rate': 100.0, 'substeps': 10, 'tip_force': [0.0, 0.2]},
    'trajectory': {'points_per_message': 100, 'rate': 1000.0},
    'disturbance': {'points_per_message': 100, 'torque.pulse.width': 0.1},
    'controller': {'absmc.k2': [10.0], 'absmc.phi_hat_limit': 2.0, 'use_sim_time': True},
}


def _value(msg):
    from rclpy.parameter import parameter_value_to_python
    value = parameter_value_to_python(msg)
    return list(value) if not isinstance(value, (str, bool, int, float)) else value


def test_paper_config_applies_in_a_namespace(processes, rclpy_context):
    """Every node started with -r __ns:=/arm and config/paper.yaml gets the file's values."""
    for name in EXPECTED_IN_NAMESPACE:
        processes.start([name, '--ros-args', '--params-file', str(PAPER),
                         '-r', '__ns:=/arm'])
    client = _Client(rclpy_context)
    for name, expected in EXPECTED_IN_NAMESPACE.items():
        params = client.client(f'/arm/{name}')
        values = client.call(lambda: params.get_parameters(list(expected))).values
        assert {k: _value(v) for k, v in zip(expected, values)} == expected, name


def test_parameters_keep_their_declared_types(tmp_path, processes, rclpy_context):
    """
    Doubles are DOUBLE: YAML integers are taken as doubles, a later integer set too.

    Also: 1e300 is the same double the offline run reads, and the declared ranges are
    the spec's, never admitting a value the node refuses.
    """
    extra = write(tmp_path, node('controller', 'absmc:\n  lam: [5, 5]\n  k2: 1e300\n'
                                 'model:\n  mass_scale: 1'))
    assert load_scenario(PAPER, extra).controller.law_gains['absmc'].lam == (5.0, 5.0)
    proc = processes.start(['controller', '--ros-args', '--params-file', str(PAPER),
                            '--params-file', str(extra)])
    client = _Client(rclpy_context)
    params = client.client('/controller')
    names = ['absmc.lam', 'absmc.k2', 'model.mass_scale']
    values = client.call(lambda: params.get_parameters(names)).values
    assert [v.type for v in values] == [ParameterType.PARAMETER_DOUBLE_ARRAY,
                                        ParameterType.PARAMETER_DOUBLE_ARRAY,
                                        ParameterType.PARAMETER_DOUBLE], processes.stop(proc)
    assert list(values[0].double_array_value) == [5.0, 5.0]
    # k2 is per joint; the file's one number is every joint's
    assert list(values[1].double_array_value) == [1e300] and values[2].double_value == 1.0

    # `ros2 param set /controller absmc.k2 20` sends an INTEGER: one k2 for every joint.
    result = client.call(lambda: params.set_parameters(
        [Parameter('absmc.k2', Parameter.Type.INTEGER, 20)])).results[0]
    value = client.call(lambda: params.get_parameters(['absmc.k2'])).values[0]
    assert value.type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert (result.successful and list(value.double_array_value) == [20.0]) or (
        not result.successful and list(value.double_array_value) == [1e300]), result.reason
    # One k2 per joint; a list of another length is refused naming it.
    result = client.call(lambda: params.set_parameters(
        [Parameter('absmc.k2', Parameter.Type.DOUBLE_ARRAY, [20.0, 40.0])])).results[0]
    value = client.call(lambda: params.get_parameters(['absmc.k2'])).values[0]
    assert result.successful and list(value.double_array_value) == [20.0, 40.0], result.reason
    result = client.call(lambda: params.set_parameters(
        [Parameter('absmc.k2', Parameter.Type.DOUBLE_ARRAY, [20.0, 40.0, 60.0])])).results[0]
    assert not result.successful and 'absmc.k2: expected 2 values' in result.reason, \
        result.reason
    result = client.call(lambda: params.set_parameters(
        [Parameter('absmc.lam', Parameter.Type.INTEGER_ARRAY, [4, 4])])).results[0]
    value = client.call(lambda: params.get_parameters(['absmc.lam'])).values[0]
    assert value.type == ParameterType.PARAMETER_DOUBLE_ARRAY, result.reason
    # 0 is in ROS's (inclusive) range from the bound, and refused with the core's reason.
    result = client.call(lambda: params.set_parameters(
        [Parameter('absmc.k2', Parameter.Type.DOUBLE, 0.0)])).results[0]
    assert not result.successful and 'absmc.k2: must be > 0' in result.reason, result.reason
    # A string stays refused, with ROS's own reason.
    result = client.call(lambda: params.set_parameters(
        [Parameter('absmc.k2', value='ten')])).results[0]
    assert not result.successful and 'Wrong parameter type' in result.reason

    specs = {spec.name: spec for spec in schema.CONTROLLER}
    described = client.call(lambda: params.describe_parameters(list(specs))).descriptors
    kinds = {'bool': ParameterType.PARAMETER_BOOL, 'integer': ParameterType.PARAMETER_INTEGER,
             'double': ParameterType.PARAMETER_DOUBLE,
             'string': ParameterType.PARAMETER_STRING,
             'double_array': ParameterType.PARAMETER_DOUBLE_ARRAY,
             'string_array': ParameterType.PARAMETER_STRING_ARRAY}
    for desc in described:
        spec = specs[desc.name]
        assert desc.type == kinds[spec.kind] and not desc.dynamic_typing, desc.name
        assert desc.read_only == spec.read_only, desc.name
        if spec.kind == 'double' and spec.minimum is not None:
            # The bound itself (never 5e-324 for > 0); an excluded one is said and refused.
            assert desc.floating_point_range[0].from_value == spec.minimum, desc.name
            assert (spec.bounds_text() in desc.additional_constraints) == bool(
                spec.exclusive_minimum), desc.name
        if spec.choices:
            assert all(c in desc.additional_constraints for c in spec.choices), desc.name
    processes.stop(proc)


def test_overrides_coercion_uses_rclpy_private_table(rclpy_context):
    """coerce_overrides relies on Node._parameter_overrides: fail loudly if rclpy changes."""
    from twolink_ros.ros.parameters import coerce_overrides
    n = Node('coerce_check', context=rclpy_context,
             parameter_overrides=[Parameter('absmc.k2', Parameter.Type.INTEGER, 7)])
    try:
        coerce_overrides(n, schema.CONTROLLER)
        # k2 is per joint: an integer in a params file is one k2 for every joint
        assert n._parameter_overrides['absmc.k2'].type_ == Parameter.Type.DOUBLE_ARRAY
        assert n._parameter_overrides['absmc.k2'].value == [7.0]
    finally:
        n.destroy_node()
