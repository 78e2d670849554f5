"""
Batched robustness sweep offline: where does the controller stop tracking.

Every grid point is the config's scenario with one combination of controller-model
mass scale (mass error), joint pulse amplitude, plant friction scale, gains of the law
(--gain LAW.GAIN, any gain of any law: every joint's, or one joint's with @JOINT; --k2
is absmc.k2), and of what a real arm adds: command latency, payload, position noise
(docs/SWEEPS.md, "Axes"); the
points of a chunk (--chunk of them) advance together (twolink_ros.core.batch: the paper
arm in closed form, an arm of a URDF by Pinocchio over the lanes; lane by lane on the
MuJoCo plant, behind sensor or actuator stages, and with the last three), the chunks run on a
Dask cluster (twolink_ros.runtime.cluster): a local one of --workers processes, or an
existing one (--scheduler, $DASK_SCHEDULER_ADDRESS); the numbers are the same on any.
Each range is ``START STOP N`` (linspace).
With no range given, the sweep is mass scale 0.5..2 (7) x pulse amplitude 0..2 N m (9).

Per point: max |e1| and RMS e1 after the settle time (default 3 s; the paper converges
by 2.8 s), peak |tau| over the run, the share of periods at the torque limit, the torque
variation (chattering: a too small k2 shows as phi_hat and tau chattering while the error
stays small), and "ok" when every joint's max |e1| after the settle time is at most
--threshold (default: a tenth of the reference's largest half range, metrics.
tracking_threshold: 0.05 rad for the paper's 0.5 rad sine) and the state
stayed finite; "diverged" when the state became non-finite or a max |e1| over the run
exceeded ``stability.DIVERGENCE_BOUND`` (a turn): the table says "div", the sweep is
written in full, and one line then counts those points (exit code 1). Gains of the
config the one-mode k2 estimate calls unstable are named on stderr first. RK4 uses
--substeps per control period (default 1: on the paper scenario it changes q by < 1e-5
rad against 10 substeps, see BENCHMARKS.md).
The table and the map show the worst joint per point; --per-joint each joint (and a
map per joint); --map-axes Y X the map over any two swept axes.

Memory does not grow with --duration (the batch keeps running metrics per point, not
series): about 6 KB per grid point (twolink_ros/runtime/budget.py). A grid above the limit
(half the available memory, or --max-memory / $TWOLINK_MAX_MEMORY) is refused before
anything is allocated, with the estimate (exit 2). Before a run estimated at more than
10 s, one line gives the estimate; progress (sim time of total, steps/s, ETA) is shown
on a terminal (from the finished chunks), one summary line otherwise; the estimate
counts the cluster's workers. Ctrl-C (also to the whole process group) exits 130,
SIGTERM 143, with one line; every task is cancelled, a local cluster stopped. A worker
killed meanwhile (the OOM killer) has its chunk run again on another (the same
numbers); a chunk that kills every worker, or the scheduler lost or not reached, ends
the sweep with one line and exit 1 (docs/SWEEPS.md).
"""

import csv
import itertools
import json
import math
import os
from pathlib import Path
import sys
import time
from typing import Dict, NamedTuple, Optional

import numpy as np

from twolink_ros.analysis.tables import jsonable
from twolink_ros.cli import options
from twolink_ros.cli.progress import interruptible, Progress
from twolink_ros.core.batch import (chunk_bounds, default_chunk, lane_by_lane, lane_gain,
                                    Lanes, of_a_urdf, simulate_batch)
from twolink_ros.core.config import require_finite_run
from twolink_ros.core.controllers import describe_laws, LAWS
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.metrics import tracking_threshold
from twolink_ros.core.plant import ENGINE_NAMES
from twolink_ros.core.stability import divergence, DIVERGENCE_BOUND, gain_warnings
from twolink_ros.formats.params_file import load_scenario
from twolink_ros.runtime import budget

# CLI axis -> (label for tables and plots, lane fields it sets); a gain's axis sets
# ``Lanes.gains`` (``gain_axes``: each --gain, and k2, the axis of --k2).
AXES = {
    'mass_scale': ('controller-model mass scale', ('mass_scale',)),
    'pulse': ('pulse amplitude [N m] (every joint)', ('pulse_amplitude',)),
    'friction_scale': ('friction scale (F_v and F_s)', ('viscous_scale', 'coulomb_scale')),
    'k2': ('ABSMC k2', ()),
    'latency': ('command latency [control periods]', ('latency',)),
    'payload': ('payload mass [kg]', ('payload_mass',)),
    'noise': ('position noise [rad]', ('position_noise',)),
}
DEFAULT_AXES = {'mass_scale': (0.5, 2.0, 7), 'pulse': (0.0, 2.0, 9)}
# Estimate the time first (short timed run) above this many lane-steps; say it above
# ANNOUNCE_S seconds.
CALIBRATE_ABOVE = 2_000_000
CALIBRATION = (1024, 20)  # lanes, steps
LANE_COST = {'lanes': 100, 'urdf': 25}  # a lane-step costs about as many batched paper-arm
# ones: lane by lane, an arm of a URDF batched (BENCHMARKS)
ANNOUNCE_S = 10.0
K2 = 'absmc.k2'  # the gain --k2 sweeps, as --gain absmc.k2 (its axis is named k2)


class GainAxis(NamedTuple):
    """A swept gain: 'law.gain' of ``batch.Lanes.gains``, and the one joint it sets."""

    gain: str
    joint: Optional[int]  # index into the scenario's joints; None: every joint
    flag: str  # the option that gave it (--gain NAME, --k2)


def _gain_names() -> str:
    """Return every gain of every law, as --gain takes them."""
    from twolink_ros.core.controllers import LAWS
    return ', '.join(f'{law}.{name}' for law, entry in LAWS.items() for name, _ in entry.params)


def add_arguments(p):
    """Arguments of ``twolink sweep``."""
    p.add_argument('config', help='params file, e.g. config/paper.yaml')
    rng = {'nargs': 3, 'metavar': ('START', 'STOP', 'N')}
    p.add_argument('--mass-scale', **rng,
                   help='controller-model mass and inertia scale (1 = exact model)')
    p.add_argument('--pulse', **rng, help='joint pulse amplitude on every joint [N m] '
                   '(start and width from the config)')
    p.add_argument('--friction-scale', **rng,
                   help='factor on the config friction F_v and F_s (needs friction)')
    p.add_argument('--gain', nargs=4, action='append', metavar=('LAW.GAIN[@JOINT]', 'START',
                                                                'STOP', 'N'),
                   help='a gain of the law the sweep runs, the same for every joint, or with '
                   "@JOINT (a name, or a number from 1) that joint's alone, the others the "
                   f"config's; repeatable; the axis is named LAW.GAIN[@JOINT]: {_gain_names()}")
    p.add_argument('--k2', **rng, help='ABSMC adaptation gain k2 (one value for every joint, '
                   'or of --k2-joint alone): --gain absmc.k2, as the axis k2')
    p.add_argument('--k2-joint', metavar='JOINT',
                   help="--k2 sets this joint's k2 only (a name, or a number from 1), the "
                   "others keep the config's")
    p.add_argument('--latency', **rng, help='command latency [control periods] (whole '
                   'numbers: what a real arm adds, docs/ENGINES.md)')
    p.add_argument('--payload', **rng, help="payload mass [kg] at the config's payload "
                   'centre of mass, unknown to the controller (plant.engine mujoco)')
    p.add_argument('--noise', **rng, help='standard deviation of the measured positions [rad]')
    p.add_argument('--controller', choices=list(LAWS),
                   help=f'law to sweep (default: the config controller type): {describe_laws()}')
    p.add_argument('--duration', type=float, help='run length [s] (default: config)')
    p.add_argument('--settle', type=float, default=3.0,
                   help='metrics "after settle" start at this time [s] (default 3)')
    p.add_argument('--threshold', type=float,
                   help='tracking ok if max |e1| after settle <= this [rad] (default: a '
                   "tenth of the reference's largest half range, 0.05 for the paper's)")
    p.add_argument('--substeps', type=int, default=1,
                   help='RK4 substeps per control period (default 1)')
    p.add_argument('--workers', type=int, default=None,
                   help='worker processes of the local cluster the sweep starts (default: '
                   'the CPUs available to this process)')
    p.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                   help='run on this existing Dask cluster (default: $DASK_SCHEDULER_ADDRESS, '
                   'else a local cluster of --workers processes)')
    p.add_argument('--chunk', type=int, default=None,
                   help='grid points per task (default 2048 for the paper arm, 64 for an arm '
                   'of a URDF; see docs/SWEEPS.md)')
    p.add_argument('--out', help='folder for sweep.csv, sweep.json and sweep.png')
    p.add_argument('--map-axes', nargs=2, metavar=('Y', 'X'),
                   help='the two axes of the map (default: mass_scale and pulse where '
                   'swept); others are reduced by their worst case; of the swept: '
                   f'{", ".join(AXES)} and each --gain LAW.GAIN[@JOINT]')
    p.add_argument('--per-joint', action='store_true',
                   help="the table's max |e1| per joint, and a map per joint "
                   '(sweep_joint<J>.png) beside the worst-joint one')
    p.add_argument('--json', action='store_true', help='print the results as JSON')
    p.add_argument('--quiet', action='store_true', help='no estimate, no progress')
    options.max_memory_argument(p, 'a grid')


def _parse_range(flag: str, values):
    """Return (start, stop, n) of ``START STOP N``; nothing is allocated yet."""
    try:
        start, stop = float(values[0]), float(values[1])
        n = float(values[2])
    except ValueError:
        raise ConfigError(f'{flag}: expected START STOP N numbers, '
                          f'got {" ".join(values)}') from None
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise ConfigError(f'{flag}: START and STOP must be finite')
    if not math.isfinite(n) or n != int(n) or n < 1:
        raise ConfigError(f'{flag}: N must be an integer >= 1, got {values[2]}')
    return start, stop, int(n)


def _given_ranges(args) -> Dict[str, tuple]:
    """Return {axis name: (flag, [START, STOP, N])} of the ranges given, in order."""
    given = {name: ('--' + name.replace('_', '-'), getattr(args, name))
             for name in AXES if getattr(args, name, None) is not None}
    for name, *values in getattr(args, 'gain', None) or ():
        if name in given:
            raise ConfigError(f'--gain: the axis {name} is given twice')
        given[name] = (f'--gain {name}', values)
    return given


def parse_ranges(args):
    """Return {axis name: (start, stop, n)} of the given ranges (or the default grid)."""
    given = _given_ranges(args)
    if not given:
        given = {name: ('--' + name.replace('_', '-'), [str(v) for v in rng])
                 for name, rng in DEFAULT_AXES.items()}
    return {name: _parse_range(flag, v) for name, (flag, v) in given.items()}


def gain_axes(args, scenario) -> Dict[str, GainAxis]:
    """
    Return the swept gains by axis name: each --gain LAW.GAIN[@JOINT], and --k2 (k2).

    Raises ConfigError naming the option: no such law or gain, no such joint, a joint of
    a gain of one value, or two axes that set the same gain of a joint.
    """
    out = {}
    if getattr(args, 'k2', None) is not None:
        out['k2'] = GainAxis(K2, joint_index('--k2-joint', args.k2_joint, scenario), '--k2')
    elif getattr(args, 'k2_joint', None) is not None:
        raise ConfigError('--k2-joint: give the --k2 range it applies to')
    for name, *_ in getattr(args, 'gain', None) or ():
        gain, at, joint = name.partition('@')
        flag = f'--gain {name}'
        try:
            per_joint = lane_gain(gain)[2]
        except ConfigError as err:
            raise ConfigError(f'{flag}: {str(err).removeprefix("gains: ")}') from None
        if at and not per_joint:
            raise ConfigError(f'{flag}: {gain} is one value for every joint; give it without '
                              '@JOINT')
        out[name] = GainAxis(gain, joint_index(flag, joint if at else None, scenario), flag)
    axes = list(out.values())
    for i, axis in enumerate(axes):
        for other in axes[:i]:
            if other.gain == axis.gain and (None in (other.joint, axis.joint)
                                            or other.joint == axis.joint):
                raise ConfigError(f'{axis.flag}: sets {axis.gain} of a joint that '
                                  f'{other.flag} sets too')
    return out


def build_grid(args, scenario):
    """Build (axes {name: values}, grid shape, Lanes) from the parsed arguments."""
    axes = {name: np.linspace(start, stop, n)
            for name, (start, stop, n) in parse_ranges(args).items()}
    fr = scenario.plant.friction
    if 'friction_scale' in axes and not (np.any(fr.viscous) or np.any(fr.coulomb)):
        raise ConfigError('--friction-scale: the config has no friction to scale '
                          '(plant friction.viscous and friction.coulomb are zero)')
    if 'payload' in axes and scenario.plant.engine != 'mujoco':
        raise ConfigError(f'--payload: the {scenario.plant.engine} plant is the '
                          "controller's own model and takes no payload; sweep a config of "
                          'plant.engine mujoco')
    if 'latency' in axes and np.any(axes['latency'] != np.round(axes['latency'])):
        raise ConfigError('--latency: START STOP N must give whole numbers of control '
                          f'periods, got {", ".join(f"{v:g}" for v in axes["latency"])}')
    swept_gains = gain_axes(args, scenario)
    shape = tuple(v.size for v in axes.values())
    combos = np.array(list(itertools.product(*axes.values())), dtype=float)
    size = combos.shape[0]
    columns, gains = {}, {}
    for i, name in enumerate(axes):
        col = combos[:, i]
        axis = swept_gains.get(name)
        if axis is None:
            for lane_field in AXES[name][1]:
                # a pulse amplitude is one value for every joint
                columns[lane_field] = col[:, None] if lane_field == 'pulse_amplitude' else col
        elif axis.joint is None:
            gains[axis.gain] = col
        else:  # the other joints keep the config's (or another axis's)
            if axis.gain not in gains:
                law, gain, _ = lane_gain(axis.gain)
                gains[axis.gain] = np.repeat(
                    [getattr(scenario.controller.law_gains[law], gain)], size, axis=0)
            gains[axis.gain][:, axis.joint] = col
    return axes, shape, Lanes.like(scenario, size=size, gains=gains, **columns)


def joint_index(flag: str, given: Optional[str], scenario) -> Optional[int]:
    """Return the index of joint ``given`` (a name, or a number from 1) of the scenario's."""
    if given is None:
        return None
    joints = list(scenario.joints)
    if given in joints:
        return joints.index(given)
    if given.isdigit() and 1 <= int(given) <= len(joints):
        return int(given) - 1
    raise ConfigError(f'{flag}: {given!r} is neither a joint of the arm '
                      f'({", ".join(joints)}) nor a number 1..{len(joints)}')


def run(args) -> int:
    """Run the sweep, print the table (or JSON), write CSV/JSON/plot into --out."""
    scenario = load_scenario(args.config)
    if args.duration is None:
        require_finite_run(scenario)  # plant.duration 0 (until stopped) is for the graph
    duration = scenario.duration if args.duration is None else args.duration
    if not math.isfinite(duration) or duration <= args.settle:
        raise ConfigError(f'--duration: {duration} s must exceed --settle {args.settle} s')
    if not (math.isfinite(args.settle) and args.settle >= 0.0):
        raise ConfigError(f'--settle: must be finite and >= 0 s, got {args.settle}')
    if args.threshold is None:
        try:
            args.threshold = tracking_threshold(scenario.reference)
        except ValueError as err:
            raise ConfigError(f'--threshold: {err}; give one') from None
    if not (math.isfinite(args.threshold) and args.threshold > 0.0):
        raise ConfigError(f'--threshold: must be > 0, got {args.threshold}')
    if args.substeps < 1:
        raise ConfigError(f'--substeps: must be >= 1, got {args.substeps}')
    workers = len(os.sched_getaffinity(0)) if args.workers is None else args.workers
    if workers < 1:
        raise ConfigError(f'--workers: must be >= 1, got {workers}')
    kind = args.controller or scenario.controller.kind
    ranges = parse_ranges(args)
    swept_gains = gain_axes(args, scenario)
    for axis in swept_gains.values():
        law = lane_gain(axis.gain)[0]
        if law != kind:
            raise ConfigError(f'{axis.flag}: {axis.gain} is a gain of {law}; the sweep runs '
                              f'{kind} (--controller {law})')
    for warning in gain_warnings(scenario, kind):
        print(f'twolink sweep: warning: {warning}', file=sys.stderr, flush=True)
    points = math.prod(n for _, _, n in ranges.values())
    for name in args.map_axes or ():
        if name not in ranges:
            raise ConfigError(f'--map-axes: {name} is not swept (swept: {", ".join(ranges)})')
    if args.map_axes and args.map_axes[0] == args.map_axes[1]:
        raise ConfigError('--map-axes: give two different axes')
    steps = int(round(duration * scenario.plant.rate))
    budget.check_memory(budget.batch_bytes(points), budget.memory_limit(args.max_memory),
                        f'the grid of {points} points',
                        'use fewer points (smaller N in the ranges; the duration does not '
                        'matter)')
    chunk = default_chunk(scenario) if args.chunk is None else args.chunk
    if chunk < 1:
        raise ConfigError(f'--chunk: must be >= 1, got {chunk}')
    tasks = len(chunk_bounds(points, chunk))
    from twolink_ros.runtime.cluster import scheduler_address
    address = scheduler_address(args.scheduler)  # checked before anything runs
    bar = Progress('twolink sweep', 1.0 / scenario.plant.rate, lanes=points,
                   enabled=not args.quiet)

    def sweep_on(client, workers):
        axes, shape, lanes = build_grid(args, scenario)
        seconds = _estimate_seconds(scenario, lanes, kind, args.substeps, duration, workers,
                                    chunk)
        if not args.quiet and seconds is not None and seconds > ANNOUNCE_S:
            print(f'twolink sweep: {points} points x {steps + 1} steps in {tasks} task(s) on '
                  f'{workers} worker(s): about {budget.format_seconds(seconds)}, '
                  f'{budget.format_bytes(budget.batch_bytes(points))}; Ctrl-C stops it',
                  file=sys.stderr, flush=True)
        return _sweep_and_report(args, scenario, axes, shape, lanes, kind, duration,
                                 workers, chunk, client, bar, swept_gains)

    def sweep():  # building a large grid and timing it take a while: interruptible too
        from twolink_ros.runtime.cluster import cluster, cluster_workers
        if address is None and (workers <= 1 or tasks == 1):
            return sweep_on(None, 1)  # one process is all it needs: no cluster
        with cluster(address, workers) as client:
            return sweep_on(client, cluster_workers(client))

    return interruptible('twolink sweep', lambda: _one_line_on_cluster_error(sweep, bar), bar)


def _one_line_on_cluster_error(body, bar) -> int:
    """Return ``body()``, or 1 with one line when the cluster fails the sweep."""
    from twolink_ros.runtime.cluster import ClusterError
    try:
        return body()
    except ClusterError as err:  # as a failed node: exit 1
        print(f'{"" if not bar.drawn else chr(10)}twolink sweep: error: {err}',
              file=sys.stderr)
        return 1


def _estimate_seconds(scenario, lanes, kind, substeps, duration, workers, chunk):
    """
    Wall time of the sweep from a short timed batch of the same law (None if small).

    Per step, the cost of a chunk grows linearly with its lanes above a thousand
    (vectorised); the chunks run ``workers`` at a time. The lanes of a paper-arm plant
    under a URDF model (or the reverse) run one after another: one lane's cost per step
    times the chunk's lanes.
    """
    steps = int(round(duration * scenario.plant.rate))
    one_by_one = lane_by_lane(scenario, lanes)
    cost = LANE_COST['lanes'] if one_by_one else LANE_COST['urdf'] if of_a_urdf(scenario) else 1
    if len(lanes) * steps <= CALIBRATE_ABOVE / cost:
        return None
    bounds = chunk_bounds(len(lanes), chunk)
    chunk = max(b - a for a, b in bounds)
    rounds = math.ceil(len(bounds) / workers)
    m = 1 if one_by_one else min(chunk, CALIBRATION[0])

    def per_step(size):
        start = time.perf_counter()
        simulate_batch(scenario, lanes.take(slice(0, size)), controller=kind,
                       substeps=substeps, settle=0.0,
                       duration=CALIBRATION[1] / scenario.plant.rate)
        return (time.perf_counter() - start) / (CALIBRATION[1] + 1)

    big = per_step(m)
    if one_by_one:
        return big * chunk * (steps + 1) * rounds
    if chunk > m:  # a fixed cost per step plus a cost per lane: two sizes give both
        small = per_step(max(m // 4, 1))
        big += max(big - small, 0.0) / (m - max(m // 4, 1)) * (chunk - m)
    return big * (steps + 1) * rounds


def _sweep_and_report(args, scenario, axes, shape, lanes, kind, duration, workers, chunk,
                      client, bar, swept_gains) -> int:
    from twolink_ros.runtime.cluster import run_batch
    start = time.perf_counter()
    result = run_batch(scenario, lanes, controller=kind, substeps=args.substeps,
                       settle=args.settle, duration=duration, chunk=chunk, progress=bar,
                       client=client)
    seconds = time.perf_counter() - start
    bar.done()
    rows = _rows(axes, shape, result, args.threshold)
    report = {
        'config': str(args.config), 'controller': kind, 'duration': duration,
        'rate': scenario.plant.rate, 'substeps': args.substeps, 'settle': args.settle,
        'engine': scenario.plant.engine,
        'threshold': args.threshold, 'joints': len(scenario.joints),
        'map_axes': list(args.map_axes) if args.map_axes else None,
        'axes': {n: v.tolist() for n, v in axes.items()},
        'gains': {name: {'gain': axis.gain, 'joint': None if axis.joint is None
                         else scenario.joints[axis.joint]}
                  for name, axis in swept_gains.items()},
        'shape': list(shape), 'points': rows,
        'timing': {'seconds': seconds, 'workers': workers, 'chunk': chunk,
                   'env_steps': result.env_steps,
                   'env_steps_per_s': result.env_steps / seconds},
    }
    if args.json:
        print(json.dumps(jsonable(report), indent=2))
    else:
        _print_table(report, args.per_joint)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        _write_csv(out / 'sweep.csv', rows)
        (out / 'sweep.json').write_text(json.dumps(jsonable(report), indent=2) + '\n')
        written = [out / 'sweep.csv', out / 'sweep.json']
        if plot_sweep(out / 'sweep.png', report):
            written.append(out / 'sweep.png')
            for joint in range(1, report['joints'] + 1) if args.per_joint else ():
                plot_sweep(out / f'sweep_joint{joint}.png', report, joint)
                written.append(out / f'sweep_joint{joint}.png')
        print('wrote ' + ', '.join(str(p) for p in written), file=sys.stderr)
    diverged = [r for r in rows if r['diverged']]
    if diverged:
        axes_of = ', '.join(f'{n} {diverged[0][n]:g}' for n in axes)
        print(f'twolink sweep: error: {len(diverged)} of {len(rows)} points diverged (first: '
              f'{axes_of}: {diverged[0]["diverged"]})', file=sys.stderr)
        return 1
    return 0


def _rows(axes, shape, result, threshold):
    ok = result.tracking_ok(threshold)
    joints = range(result.max_error_after_settle.shape[1])
    rows = []
    for i in range(len(result.lanes)):
        idx = np.unravel_index(i, shape)
        row = {name: float(values[j]) for (name, values), j in zip(axes.items(), idx)}
        for key, metric in (('max_err', result.max_error_after_settle),
                            ('rms_err', result.rms_error_after_settle),
                            ('peak_tau', result.peak_torque),
                            ('saturated', result.saturated_fraction),
                            ('torque_variation', result.torque_variation)):
            row.update({f'{key}_{j + 1}': float(metric[i, j]) for j in joints})
        row['finite'] = bool(result.finite[i])
        row['ok'] = bool(ok[i])
        row['diverged'] = divergence(result.max_abs_error[i], row['finite']) or ''
        rows.append(row)
    return rows


def _write_csv(path, rows):
    with open(path, 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _print_table(report, per_joint=False):
    names = list(report['axes'])
    joints = report['joints']
    # Two joints (or asked): a column per joint; more: the worst joint's.
    shown = ((f'joint {", ".join(map(str, range(1, joints + 1)))}',
              [[j] for j in range(1, joints + 1)]) if joints == 2 or per_joint else
             (f'worst of {joints} joints', [list(range(1, joints + 1))]))
    print(f"{report['controller']} sweep of {report['config']}: {len(report['points'])} "
          f"points, {report['duration']:g} s at {report['rate']:g} Hz, "
          f"{ENGINE_NAMES[report['engine']]} substeps {report['substeps']}")
    print(f"errors [rad] after t >= {report['settle']:g} s ({shown[0]}); peak |tau| [N m] "
          'over the run; sat = % of periods at the torque limit, tvar = sum |d tau| per s '
          '[N m/s] (chattering), both worst joint; '
          f"ok = every max |e1| <= {report['threshold']:g} rad and finite; div = diverged "
          f'(non-finite, or a max |e1| over the run > {DIVERGENCE_BOUND:.4g} rad)')
    columns = [(f'{label}{"" if len(shown[1]) == 1 else group[0]}', key, group)
               for label, key in (('max_e', 'max_err'), ('rms_e', 'rms_err'),
                                  ('tau', 'peak_tau'))
               for group in shown[1]]
    every = list(range(1, joints + 1))
    widths = [max(14, len(n)) for n in names]  # a gain's axis may be named longer
    header = ([f'{n:>{w}s}' for n, w in zip(names, widths)]
              + [f'{c[0]:>9s}' for c in columns] + ['  sat%', '    tvar', '  ok'])
    print(' '.join(header))
    for row in report['points']:
        cells = [f'{row[n]:{w}.4g}' for n, w in zip(names, widths)]
        cells += [f'{max(row[f"{key}_{j}"] for j in group):9.4g}' for _, key, group in columns]
        cells.append(f"{100 * max(row[f'saturated_{j}'] for j in every):6.2f}")
        cells.append(f"{max(row[f'torque_variation_{j}'] for j in every):8.3g}")
        cells.append('  yes' if row['ok'] else '  div' if row['diverged'] else '   no')
        print(' '.join(cells))
    n_ok = sum(r['ok'] for r in report['points'])
    timing = report['timing']
    print(f"tracking ok at {n_ok} of {len(report['points'])} points; "
          f"{timing['seconds']:.2f} s wall, {timing['env_steps_per_s']:.3g} env-steps/s "
          f"on {timing['workers']} worker(s)")


def _worst(report, joint=None):
    """
    Max error after settle as an array of the grid shape (inf: diverged).

    Of the worst joint per point, or of ``joint`` (1-based) alone.
    """
    every = range(1, report['joints'] + 1) if joint is None else (joint,)
    err = np.array([max(r[f'max_err_{j}'] for j in every) if r['finite'] else np.inf
                    for r in report['points']], dtype=float)
    err[np.isnan(err)] = np.inf
    return err.reshape(report['shape'])


def plot_sweep(path, report, joint=None) -> bool:
    """
    Plot the worst-joint (or ``joint``'s) max error after settle over the grid into ``path``.

    A heatmap for two swept axes (``report['map_axes']``, else mass scale and pulse
    preferred), a curve for one, with the threshold marked; further swept axes are
    reduced by their worst case. Returns False (nothing written) when no axis has more
    than one value.
    """
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    names = list(report['axes'])
    swept = [i for i, n in enumerate(names) if len(report['axes'][n]) > 1]
    if not swept:
        return False
    err = _worst(report, joint)
    chosen = report.get('map_axes')
    if chosen:
        keep = [names.index(name) for name in chosen if names.index(name) in swept]
    else:
        keep = sorted(swept, key=lambda i: (names[i] not in ('mass_scale', 'pulse'), i))[:2]
    if not keep:
        return False
    which = 'worst joint' if joint is None else f'joint {joint}'
    err = np.max(err, axis=tuple(i for i in range(err.ndim) if i not in keep))
    thr = report['threshold']
    fig = Figure(figsize=(7.0, 5.0), layout='constrained')
    ax = fig.add_subplot()
    reduced = [names[i] for i in swept if i not in keep]
    note = f' (worst over {", ".join(reduced)})' if reduced else ''
    ax.set_title(f"{report['controller']}: {which}'s max |e1| after {report['settle']:g} s"
                 f'{note}\n'
                 f'x = not tracking (> {thr:g} rad or diverged); white line: {thr:g} rad',
                 fontsize=10)
    if len(keep) == 1:
        x = np.asarray(report['axes'][names[keep[0]]])
        shown = np.where(np.isfinite(err), err, np.nan)
        ax.semilogy(x, shown, 'o-', label=which)
        ax.axhline(thr, color='tab:red', ls='--', label=f'threshold {thr:g} rad')
        bad = ~(err <= thr)
        ax.plot(x[bad], np.full(bad.sum(), thr), 'x', color='k', ms=8)
        ax.set_xlabel(_label(report, names[keep[0]]))
        ax.set_ylabel('max |e1| after settle [rad]')
        ax.legend()
    else:
        ix, iy = keep  # heatmap: first kept axis on y (rows), second on x
        ya, xa = (np.asarray(report['axes'][names[i]]) for i in (ix, iy))
        grid = err if ix < iy else err.T
        finite = grid[np.isfinite(grid) & (grid > 0)]
        lo = max(finite.min(), 1e-6) if finite.size else 1e-6
        hi = max(finite.max(), lo * 10.0) if finite.size else 1.0
        masked = np.ma.masked_invalid(np.where(np.isfinite(grid), np.maximum(grid, lo), np.nan))
        cmap = _cmap()
        mesh = ax.pcolormesh(_edges(xa), _edges(ya), masked, norm=LogNorm(lo, hi), cmap=cmap,
                             shading='flat')
        fig.colorbar(mesh, ax=ax, label=f'{which} max |e1| after settle [rad]')
        yy, xx = np.meshgrid(ya, xa, indexing='ij')
        bad = ~(grid <= thr)
        ax.plot(xx[bad], yy[bad], 'x', color='k', ms=7)
        if xa.size > 1 and ya.size > 1 and np.isfinite(grid).any():
            ax.contour(xx, yy, np.where(np.isfinite(grid), grid, hi * 10.0), levels=[thr],
                       colors='white', linewidths=1.5)
        ax.set_xlabel(_label(report, names[iy]))
        ax.set_ylabel(_label(report, names[ix]))
    fig.savefig(path, dpi=120)
    return True


def _label(report, axis: str) -> str:
    """Return the label of ``axis`` in plots: the quantity, or the gain and its joint."""
    gain = report.get('gains', {}).get(axis)
    if gain is None:
        return AXES[axis][0]
    return gain['gain'] + ('' if gain['joint'] is None else f" of {gain['joint']}")


def _cmap():
    from matplotlib import colormaps
    return colormaps['viridis'].with_extremes(bad='0.15')  # grey: diverged points


def _edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges around sorted grid centres (for pcolormesh)."""
    if centres.size == 1:
        return np.array([centres[0] - 0.5, centres[0] + 0.5])
    mid = 0.5 * (centres[1:] + centres[:-1])
    return np.concatenate([[2 * centres[0] - mid[0]], mid, [2 * centres[-1] - mid[-1]]])
