"""The paper's figures and metrics from a recorded bag, side by side with the paper.

Reads only the bag (MCAP or sqlite3; a bag cut short is read up to where it stops)
and writes to --out: Figs. 5-11 as PNG, report.md (metrics, the paper's numbers, where
and why the reproduction differs), metrics.json and series.csv. The controller kind,
gains, friction and contact force are not recorded in the bag; --config names the
params file the bag was recorded with, for the notes only (metrics come from the bag).
"""

import json
from pathlib import Path

from twolink_ros.analysis import paper, plots, tables
from twolink_ros.analysis.bag_series import read_bag


def add_arguments(p):
    """Arguments of ``twolink report``."""
    p.add_argument('bag', help='rosbag2 bag folder (or its .mcap/.db3 file)')
    p.add_argument('--out', required=True, metavar='DIR',
                   help='folder for report.md, metrics.json, series.csv and the figures')
    p.add_argument('--config', metavar='YAML',
                   help='params file the bag was recorded with (for the notes only)')
    p.add_argument('--label', default=None,
                   help='controller name for the report (default: from the bag folder name)')
    p.add_argument('--json', action='store_true', help='print the metrics JSON to stdout')


def run(args) -> int:
    """Read the bag, write the report, print where the files are."""
    out_dir = tables.prepare_out_dir(args.out)
    label = args.label or infer_label(args.bag)
    bag = read_bag(args.bag, label=label)
    notes = []
    if args.config:
        from twolink_ros.core.config import load_scenario
        notes = paper.scenario_notes(load_scenario(args.config))
        notes.insert(0, f'Values from `{args.config}` (given with --config; not read from '
                        'the bag).')
    evaluation = paper.evaluate(bag.result, bag.joints)
    data = metrics_dict(evaluation, label, bag.joints)
    data['bag'] = {'path': str(bag.path), 'storage': bag.storage, 'steps': bag.stamps,
                   'dropped': bag.dropped, 'missing': bag.missing, 'absent': list(bag.absent),
                   'rejected': bag.rejected, 'duplicates': bag.duplicates, 'gaps': bag.gaps,
                   'applied_torque_error': bag.applied_torque_error,
                   'recovered': bag.recovered, 'recovery_note': bag.recovery_note}
    files = write_report(bag.result, evaluation, out_dir, bag.joints, data,
                         title=f'twolink report: {bag.path.name} ({label})',
                         source_lines=bag.summary(), config_notes=notes)
    if args.json:
        print((out_dir / 'metrics.json').read_text(), end='')
        return 0
    print('\n'.join(bag.summary()))
    print()
    print(tables.comparison_table(evaluation.rows(), bag.joints))
    print(f'\nWrote {len(files)} files to {out_dir}/:')
    print(tables.bullet_list(str(f) for f in files))
    print(f'\nReport: {out_dir / "report.md"}')
    return 0


def infer_label(bag) -> str:
    """Controller kind from the bag folder name, e.g. 'run_pd_gravity' -> 'pd_gravity'.

    Looks for a known controller kind among the name's '_'/'-'/'.'-separated words
    (longest first, so 'absmc' is not read as 'smc'); else the folder name itself.
    """
    from twolink_ros.core.controllers import GAINS
    path = Path(bag)
    name = (path.parent.name if path.is_file() else path.name) or path.resolve().name
    low = name.lower().replace('-', '_').replace('.', '_')
    words = low.split('_')
    for kind in sorted(GAINS, key=len, reverse=True):
        parts = kind.split('_')
        for i in range(len(words) - len(parts) + 1):
            if words[i:i + len(parts)] == parts:
                return kind
    return name


def metrics_dict(evaluation: paper.Evaluation, controller: str, joints) -> dict:
    """JSON-ready metrics: RunMetrics.as_dict of the whole run plus the paper comparison.

    Top-level keys per joint (``max_abs_error``, ``rms_error`` [rad], ``peak_torque``
    [N m], ...) and ``phi_hat_mse`` are those of ``compute_metrics`` over the whole run,
    plus ``max_error_time`` [s]; ``paper`` holds the regimes, the paper's numbers and
    the comparison rows. Non-finite values become null in the written JSON.
    """
    data = evaluation.full.metrics.as_dict(tuple(joints))
    for joint, tmax in zip(joints, evaluation.full.max_error_time):
        data[joint]['max_error_time'] = tmax
    data['controller'] = controller
    data['joints'] = list(joints)
    data['units'] = {'error': 'rad', 'torque': 'N m', 'time': 's',
                     'torque_variation': 'N m/s', 'phi_hat_mse': '(N m)^2',
                     'max_error_percent': '% of 0.5 rad'}
    data['paper'] = evaluation.as_dict()
    return data


def write_report(result, evaluation, out_dir, joints, data: dict, title: str,
                 source_lines=(), config_notes=()) -> list:
    """Write series.csv, Figs. 5-11, metrics.json and report.md to ``out_dir``.

    Returns the paths written; OutputError if a file cannot be written.
    """
    out_dir = Path(out_dir)
    files = [tables.write_csv(result, out_dir / 'series.csv', joints)]
    figures = plots.write_figures(result, out_dir, joints, evaluation)
    metrics_path = out_dir / 'metrics.json'
    report_path = out_dir / 'report.md'
    listed = files + figures + [metrics_path, report_path]
    data = dict(data, outputs=[str(f) for f in listed])
    tables.write_text(metrics_path, json.dumps(tables.jsonable(data), indent=2,
                                               allow_nan=False) + '\n')
    tables.write_text(report_path, tables.report_markdown(
        title, evaluation, source_lines, config_notes, figures, listed))
    return listed
