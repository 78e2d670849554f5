"""Run a scenario's closed loop offline and print its metrics."""

import json
import sys

from twolink_ros.core.config import load_scenario
from twolink_ros.core.metrics import compute_metrics
from twolink_ros.core.simulation import simulate


def add_arguments(p):
    """Arguments of ``twolink sim``."""
    p.add_argument('config', help='params file, e.g. config/paper.yaml')
    p.add_argument('--json', action='store_true', help='print metrics as JSON')
    p.add_argument('--controller', choices=['absmc', 'computed_torque', 'smc', 'pd_gravity'],
                   help='override the controller type of the config')
    p.add_argument('--out', help='folder for the CSV time series and the figures')


def run(args) -> int:
    """Simulate, print metrics."""
    scenario = load_scenario(args.config)
    result = simulate(scenario, args.controller, progress=_progress if not args.json else None)
    metrics = compute_metrics(result.t, result.e1, result.tau, result.phi, result.phi_hat)
    data = metrics.as_dict(scenario.joints)
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        for joint in scenario.joints:
            print(joint, data[joint])
    return 0


def _progress(k, n):
    print(f'\rsimulating {100 * k // max(n - 1, 1):3d} %', end='', file=sys.stderr, flush=True)
