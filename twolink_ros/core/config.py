"""
A whole closed-loop run (``Scenario``) from flat, per-node parameters.

The parameters come from params files (``twolink_ros.formats.params_file``), a node's
``--ros-args`` (``twolink_ros.ros.arguments``) or a bag's recorded parameters; every
value is validated by the schema (``twolink_ros.core.params``) as the node that takes
it validates it. ``graph_overrides`` is what a run of the graph sets on top of a file.
"""

from dataclasses import dataclass
from typing import Any, Dict, List, Optional

from twolink_ros.core import builders
from twolink_ros.core import params as schema
from twolink_ros.core.controllers import ControllerConfig
from twolink_ros.core.disturbances import DisturbanceConfig
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.plant import PlantConfig

# The run length is a plant parameter of no config dataclass: its spec is its one place.
DURATION = next(spec for spec in schema.PLANT if spec.name == 'duration')


@dataclass(frozen=True)
class Scenario:
    """A whole closed-loop run: plant, reference, disturbance and controller."""

    joints: tuple
    plant: PlantConfig
    reference: Any
    disturbance: DisturbanceConfig
    controller: ControllerConfig
    duration: float = DURATION.default
    mode: str = 'lockstep'

    def __post_init__(self):
        object.__setattr__(self, 'duration', DURATION.bounds.check_finite(
            'plant.duration', self.duration))
        period = 1.0 / self.plant.rate
        for where, dset in (('torque', self.disturbance.torque), ('tip', self.disturbance.tip)):
            if dset.shortest_width() < period:
                raise ConfigError(f'disturbance.{where}: a pulse or impulse width '
                                  f'{dset.shortest_width()} s is shorter than the control '
                                  f'period {period} s and would not be seen')

    @property
    def steps(self) -> int:
        """Count the control periods of the run."""
        return int(round(self.duration * self.plant.rate))


def graph_joints(nodes: Dict[str, Dict[str, Any]]) -> Dict[str, List[str]]:
    """
    Return the joints for each node of the graph that leaves ``joints`` unset.

    They are the controller's (given, or its model URDF's from the root to the tip frame),
    else the plant's: one file for an arm of a URDF need not list its joints, nor every
    node repeat them. Empty when neither names joints or a URDF (the paper arm's).
    """
    unset = [name for name in schema.SCHEMAS if nodes.get(name, {}).get('joints') is None]
    for section in ('controller', 'plant'):
        values = schema.with_defaults(schema.NODE_SCHEMAS[section], nodes.get(section, {}),
                                      section)
        if unset and (values['joints'] is not None
                      or values[f'{builders.URDF_PREFIX[section]}.urdf']):
            joints = list(builders.node_joints(section, values))
            return {name: joints for name in unset}
    return {}


def graph_overrides(nodes: Dict[str, Dict[str, Any]], duration: Optional[float] = None,
                    controller: Optional[str] = None, record: bool = True,
                    keep_subscribers: bool = False) -> Dict[str, Dict[str, Any]]:
    """
    Return the values a run of the graph sets on top of its params file, per node.

    For `twolink run` and the launch alike: the graph's joints for the nodes that leave
    them unset (``graph_joints``), the plant's ``duration`` [s] (None: the file's), its
    ``wait_for_subscribers`` (the controller, and the recorder if ``record``; at least the
    file's if ``keep_subscribers``) and the controller's ``type`` (None: the file's).
    """
    body = {name: {'joints': list(joints)}  # a list each: no YAML alias
            for name, joints in graph_joints(nodes).items()}
    plant = body.setdefault('plant', {})
    if duration is not None:
        plant['duration'] = duration
    wanted = 1 + bool(record)
    if keep_subscribers:
        wanted = max(wanted, int(nodes.get('plant', {}).get('wait_for_subscribers', 1)))
    plant['wait_for_subscribers'] = wanted
    if controller:
        body.setdefault('controller', {})['type'] = controller
    return body


def with_graph_joints(nodes: Dict[str, Dict[str, Any]],
                      filled: Optional[Dict[str, List[str]]] = None) -> Dict[str, Dict[str, Any]]:
    """Return ``nodes`` with ``filled`` (default ``graph_joints``) given to the nodes."""
    filled = graph_joints(nodes) if filled is None else filled
    return {name: {**values, **({'joints': filled[name]} if name in filled else {})}
            for name, values in nodes.items()}


def scenario_from_params(nodes: Dict[str, Dict[str, Any]]) -> Scenario:
    """
    Scenario from flat per-node parameters (unknown names are rejected).

    Every node's values are validated as that node validates them at start-up
    (``params.validate_node``), also those the offline run does not use (safety,
    command_format, the recorder's and player's).
    """
    for name in sorted(set(nodes) - set(schema.NODE_SCHEMAS)):
        hint = schema.did_you_mean(name, schema.NODE_SCHEMAS)
        if hint:  # another node's section is left to it; a near miss is a typo
            raise ConfigError(f'{name}: unknown node section{hint}')
    nodes = with_graph_joints({name: nodes.get(name, {}) for name in schema.NODE_SCHEMAS})
    merged = {name: builders.validate_node(name, nodes[name]) for name in schema.NODE_SCHEMAS}
    joints = {name: builders.node_joints(name, merged[name]) for name in schema.SCHEMAS}
    if len(set(joints.values())) != 1:
        raise ConfigError(f'joints: every node must use the same joints, got {joints}')
    plant = merged['plant']
    return Scenario(joints=joints['plant'],
                    plant=builders.plant_from_params(plant),
                    reference=builders.reference_from_params(merged['trajectory']),
                    disturbance=builders.disturbance_from_params(merged['disturbance']),
                    controller=builders.controller_from_params(merged['controller']),
                    duration=plant['duration'], mode=plant['mode'])


def ignored_bag_settings(nodes: Dict[str, Dict[str, Any]], bag, where: str) -> Optional[str]:
    """
    Return the line saying a params file's recorder ``bag``/``overwrite`` is ignored.

    ``twolink run`` and the launch file own the bag of the run they start (``bag``): a
    params file can neither point it elsewhere nor make it replace an earlier bag.
    ``nodes`` is ``read_params_files(...)``, ``where`` the file(s) named in the line;
    None if the file sets neither.
    """
    recorder = nodes.get('recorder', {})
    ignored = [f'recorder.{key}: {recorder[key]!r}' for key in ('bag', 'overwrite')
               if recorder.get(key) not in (None, '', False)]
    if not ignored:
        return None
    return (f'{where}: {" and ".join(ignored)} ignored: this run records into {bag} (a '
            "params file neither names a run's bag nor lets it replace one)")


def require_finite_run(scenario: Scenario) -> Scenario:
    """Return ``scenario`` if it can run offline: ``plant.duration`` 0 means until stopped."""
    if scenario.duration <= 0.0:
        raise ConfigError(f'plant.duration: an offline run needs a duration > 0 s, got '
                          f'{scenario.duration:g} (0 = until stopped, for the graph only)')
    return scenario
