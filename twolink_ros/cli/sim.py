"""
Run a scenario's closed loop offline (no ROS graph) and report it against the paper.

Prints the metrics of the whole run (per joint: max and RMS tracking error in rad,
peak torque in N m, ...) and the paper's numbers side by side: "without disturbance"
over the steps before the disturbance onset, "with disturbance" over the full run.
With --out, also writes the time series (series.csv, one column per signal and joint,
units in the header), the paper's Figs. 5-11 as PNG, metrics.json and report.md.
Progress goes to stderr when it is a terminal.
"""

from dataclasses import replace
import json
import sys

from twolink_ros.analysis import paper, tables
from twolink_ros.cli.report import metrics_dict, write_outputs
from twolink_ros.core.config import load_scenario
from twolink_ros.core.controllers import GAINS
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.simulation import simulate


def add_arguments(p):
    """Arguments of ``twolink sim``."""
    p.add_argument('config', help='params file, e.g. config/paper.yaml')
    p.add_argument('--json', action='store_true',
                   help='print the metrics as JSON (stdout) instead of tables')
    p.add_argument('--controller', choices=sorted(GAINS),
                   help='override the controller type of the config')
    p.add_argument('--duration', type=float, metavar='S',
                   help='override the run length plant.duration [s]')
    p.add_argument('--out', metavar='DIR',
                   help='folder for series.csv, the figures, metrics.json and report.md')


def run(args) -> int:
    """Simulate, print metrics and the paper comparison, write outputs to --out."""
    scenario = load_scenario(args.config)
    if args.duration is not None:
        if not args.duration > 0.0:
            raise ConfigError(f'--duration: must be > 0 s, got {args.duration}')
        scenario = replace(scenario, duration=args.duration)
    out_dir = tables.prepare_out_dir(args.out) if args.out else None
    progress = Progress(sys.stderr) if sys.stderr.isatty() else None
    result = simulate(scenario, args.controller, progress=progress)
    if progress is not None:
        progress.done()
    joints = tuple(scenario.joints)
    evaluation = paper.evaluate(result, joints)
    notes = paper.scenario_notes(replace(scenario, controller=replace(
        scenario.controller, kind=result.controller)))
    data = metrics_dict(evaluation, result.controller, joints)
    data['config'] = str(args.config)
    data['duration'] = float(scenario.duration)
    files = []
    if out_dir is not None:
        files = write_outputs(result, evaluation, out_dir, joints, data,
                              title=f'twolink sim {args.config} ({result.controller})',
                              source_lines=[f'Offline closed loop of `{args.config}`, '
                                            f'controller {result.controller}, '
                                            f'{result.t.size} steps.'],
                              config_notes=notes)
        data['outputs'] = [str(f) for f in files]
    if args.json:
        print(json.dumps(tables.jsonable(data), indent=2, allow_nan=False))
        return 0
    print(f'twolink sim: {args.config}, controller {result.controller}, '
          f'{result.t[0]:g} .. {result.t[-1]:g} s ({result.t.size} steps)\n')
    print('Whole run:\n')
    print(tables.metrics_table(evaluation.full.metrics, joints))
    print("\nThe paper's numbers side by side (without disturbance: before the onset; "
          'with: the full run):\n')
    print(tables.comparison_table(evaluation.rows(), joints))
    print('\nWhere we differ:')
    print(tables.bullet_list(evaluation.findings()))
    print('\nOur values of what the paper leaves open:')
    print(tables.bullet_list(notes))
    if files:
        print(f'\nWrote {len(files)} files to {out_dir}/:')
        print(tables.bullet_list(f.name for f in files))
    return 0


class Progress:
    """``simulate`` progress callback printing a percentage on one terminal line."""

    def __init__(self, stream):
        self.stream = stream

    def __call__(self, k: int, n: int) -> None:
        """Show step ``k`` of ``n``."""
        pct = 100 * k // max(n - 1, 1)
        print(f'\rsimulating {pct:3d} % (step {k} of {n - 1})', end='', file=self.stream,
              flush=True)

    def done(self) -> None:
        """Clear the progress line."""
        print('\r' + ' ' * 48 + '\r', end='', file=self.stream, flush=True)
