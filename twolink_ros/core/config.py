"""
Read a ROS 2 params file (``node: ros__parameters: ...``) into a Scenario.

The same file is passed to the nodes with ``--ros-args --params-file``; here it is
read without ROS so the offline simulation runs the identical configuration.
"""

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict

from twolink_ros.core import params as schema
from twolink_ros.core.controllers import ControllerConfig
from twolink_ros.core.disturbances import DisturbanceConfig
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.plant import PlantConfig
from twolink_ros.core.validate import non_negative
import yaml


def flatten(tree: Dict[str, Any], prefix: str = '') -> Dict[str, Any]:
    """Nested dict to dotted names, as ROS 2 reads nested parameters."""
    flat = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def read_params_files(*paths) -> Dict[str, Dict[str, Any]]:
    """Flat parameters per node name from several files, later files winning."""
    merged: Dict[str, Dict[str, Any]] = {}
    for path in paths:
        for node, flat in read_params_file(path).items():
            merged.setdefault(node, {}).update(flat)
    return merged


def read_params_file(path) -> Dict[str, Dict[str, Any]]:
    """Flat parameters per node name; the ``/**`` section is merged into every node."""
    path = Path(path)
    try:
        tree = yaml.safe_load(path.read_text())
    except OSError as err:
        raise ConfigError(f'{path}: cannot read ({err.strerror})') from None
    except yaml.YAMLError as err:
        raise ConfigError(f'{path}: not valid YAML ({err})') from None
    if not isinstance(tree, dict):
        raise ConfigError(f'{path}: expected a mapping of node names')
    common: Dict[str, Any] = {}
    nodes: Dict[str, Dict[str, Any]] = {}
    for node, body in tree.items():
        if not isinstance(body, dict) or not isinstance(body.get('ros__parameters'), dict):
            raise ConfigError(f'{node}: expected "ros__parameters:" under the node name')
        flat = flatten(body['ros__parameters'])
        if node in ('/**', '**'):
            common.update(flat)
        else:
            nodes[str(node).strip('/').split('/')[-1]] = flat
    names = set(schema.SCHEMAS) | set(nodes)
    return {name: {**common, **nodes.get(name, {})} for name in names}


@dataclass(frozen=True)
class Scenario:
    """A whole closed-loop run: plant, reference, disturbance and controller."""

    joints: tuple
    plant: PlantConfig
    reference: Any
    disturbance: DisturbanceConfig
    controller: ControllerConfig
    duration: float = 20.0
    mode: str = 'lockstep'

    def __post_init__(self):
        non_negative('plant.duration', self.duration)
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


def scenario_from_params(nodes: Dict[str, Dict[str, Any]]) -> Scenario:
    """Scenario from flat per-node parameters (unknown names are rejected)."""
    merged = {name: schema.with_defaults(spec, nodes.get(name, {}), name)
              for name, spec in schema.SCHEMAS.items()}
    joints = {name: schema.joints_from_params(p) for name, p in merged.items()}
    if len(set(joints.values())) != 1:
        raise ConfigError(f'joints: every node must use the same joints, got {joints}')
    plant = merged['plant']
    return Scenario(joints=joints['plant'],
                    plant=schema.plant_from_params(plant),
                    reference=schema.reference_from_params(merged['trajectory']),
                    disturbance=schema.disturbance_from_params(merged['disturbance']),
                    controller=schema.controller_from_params(merged['controller']),
                    duration=plant['duration'], mode=plant['mode'])


def load_scenario(*paths) -> Scenario:
    """Scenario from params files such as ``config/paper.yaml`` (later files win)."""
    nodes = read_params_files(*paths)
    ours = {name: nodes[name] for name in schema.SCHEMAS}
    return scenario_from_params(ours)
