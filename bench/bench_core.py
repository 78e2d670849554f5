#!/usr/bin/env python3
"""
Benchmark of the offline core: ``simulate`` against SciPy, and the batched sweep.

(a) The paper scenario (20 s at 1 kHz, RK4 with the config's substeps) through
    ``simulate``, timed, against the same sampled-data closed loop with each control
    period integrated by ``scipy.integrate.solve_ivp`` (RK45, zero-order hold). The
    accuracy of both is measured against a fine-step reference (``simulate`` with
    --ref-substeps RK4 substeps; its own error is estimated from half as many). The
    loosest solve_ivp tolerance that is at least as accurate as ``simulate`` is then
    timed against ``simulate`` in interleaved repeats of the same run.
(b) ``simulate_batch`` throughput in env-steps/s (one env-step = one control period of
    one lane), over a grid of mass scale x pulse amplitude, for several lane counts,
    worker counts and RK4 substeps; and the accuracy of a one-substep batch lane.

Prints the figures and writes bench/results/core.json (and core.png).
Run from the repository root: ``.venv/bin/python bench/bench_core.py``.
"""

import argparse
from dataclasses import replace
import json
import os
from pathlib import Path
import platform
import statistics
import subprocess
import sys
import time

from bench_pingpong import cpu_model  # bench/ is the script's directory
import numpy as np
import scipy
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from twolink_ros.core.batch import Lanes, simulate_batch  # noqa: E402
from twolink_ros.core.controllers import make_controller  # noqa: E402
from twolink_ros.core.plant import arm_dynamics, PlantSimulator  # noqa: E402
from twolink_ros.core.simulation import simulate  # noqa: E402
from twolink_ros.formats.params_file import load_scenario  # noqa: E402


def machine() -> dict:
    """Describe the machine: CPUs, CPU model, Python and library versions, load."""
    return {'nproc': len(os.sched_getaffinity(0)), 'cpu_count': os.cpu_count(),
            'cpu_model': cpu_model('unknown'), 'python': platform.python_version(),
            'numpy': np.__version__, 'scipy': scipy.__version__,
            'platform': platform.platform(), 'loadavg_start': list(os.getloadavg()),
            'commit': _git_commit()}


def _git_commit() -> str:
    try:
        return subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=ROOT, text=True,
                              capture_output=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return 'unknown'


def log(msg: str) -> None:
    """Print one line of a bench's progress at once."""
    print(msg, flush=True)


def bench_scenario(args):
    """Return the scenario of ``args.config``, its duration ``args.duration`` if given."""
    scenario = load_scenario(args.config)
    return scenario if args.duration is None else replace(scenario, duration=args.duration)


def timed(fn, *args, **kwargs):
    """Call ``fn`` and return (wall seconds, result)."""
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return time.perf_counter() - start, out


def simulate_solve_ivp(scenario, rtol: float, atol: float) -> dict:
    """
    Run ``simulate``'s closed loop with each held period integrated by solve_ivp RK45.

    Same controller object, reference, disturbance and order of operations as
    ``simulate``; only the plant integration differs. The right-hand side is the
    plant's float dynamics (the same arithmetic ``PlantSimulator.step`` uses), wrapped
    to SciPy's ``f(t, y) -> ndarray``. Returns q (N, 2) at the control instants and
    the total number of right-hand-side evaluations.
    """
    ctrl = make_controller(scenario.controller)
    plant = PlantSimulator(scenario.plant)
    period_ns = scenario.plant.period_ns
    n = scenario.steps + 1
    q_rec = np.zeros((n, 2))
    nfev = 0
    x = plant.x.copy()
    for k in range(n):
        tk = k * period_ns * 1e-9
        q, v = x[:2].copy(), x[2:].copy()
        ref = scenario.reference.sample(tk)
        tau_d, tip = scenario.disturbance.sample(tk)
        out = ctrl.update(tk, q, v, ref)
        q_rec[k] = q
        if k + 1 < n:
            u = plant.arm_inputs(out.tau, tau_d, tip)

            def rhs(t, y, u=u):
                return np.array(arm_dynamics(t, y.tolist(), u, plant.dynamics_params()))

            dt = ((k + 1) * period_ns - k * period_ns) * 1e-9
            sol = solve_ivp(rhs, (tk, tk + dt), x, method='RK45', rtol=rtol, atol=atol)
            if sol.status != 0:
                raise RuntimeError(f'solve_ivp failed at t = {tk}: {sol.message}')
            x = sol.y[:, -1].copy()
            nfev += sol.nfev
    return {'q': q_rec, 'nfev': nfev}


def with_substeps(scenario, substeps: int):
    """Return the scenario with another RK4 substep count."""
    return replace(scenario, plant=replace(scenario.plant, substeps=substeps))


def max_err(q, q_ref) -> float:
    """Max |q - q_ref| over the run and both joints [rad]."""
    return float(np.max(np.abs(np.asarray(q) - np.asarray(q_ref))))


def bench_simulate(scenario, args, log) -> dict:
    """Part (a): simulate vs solve_ivp, accuracy against a fine-step reference."""
    n_ref = args.ref_substeps
    log(f'(a) reference: simulate with {n_ref} and {n_ref // 2} RK4 substeps ...')
    t_ref, ref = timed(simulate, with_substeps(scenario, n_ref))
    _, half = timed(simulate, with_substeps(scenario, n_ref // 2))
    q_ref = ref.q
    ref_err = max_err(half.q, q_ref)  # first-order in h here (Coulomb sgn): ~ err(n_ref)
    log(f'    reference took {t_ref:.1f} s; |q(N/2) - q(N)| = {ref_err:.2e} rad')

    log(f'    simulate ({scenario.plant.substeps} substeps), solve_ivp tolerance search ...')
    t_sim, sim = timed(simulate, scenario)
    err_sim = max_err(sim.q, q_ref)
    log(f'    simulate: {t_sim:.2f} s, max |q - q_ref| = {err_sim:.2e} rad')
    search = []
    chosen = None
    for tol in args.tolerances:
        rtol, atol = tol, tol * args.atol_factor
        t_ivp, res = timed(simulate_solve_ivp, scenario, rtol, atol)
        err = max_err(res['q'], q_ref)
        search.append({'rtol': rtol, 'atol': atol, 'seconds': t_ivp, 'max_q_error': err,
                       'nfev': res['nfev']})
        log(f'    solve_ivp rtol={rtol:.0e} atol={atol:.0e}: {t_ivp:.2f} s, '
            f'max |q - q_ref| = {err:.2e} rad, {res["nfev"]} f-evals')
        if err <= err_sim:
            chosen = search[-1]
            break
    if chosen is None:
        chosen = min(search, key=lambda s: s['max_q_error'])
        log('    no tolerance tried reached the accuracy of simulate; timing the most '
            'accurate one')
    log(f'    timing: {args.repeat} interleaved repeats of simulate and solve_ivp '
        f'(rtol={chosen["rtol"]:.0e}) ...')
    sim_times, ivp_times = [], []
    for _ in range(args.repeat):
        sim_times.append(timed(simulate, scenario)[0])
        ivp_times.append(timed(simulate_solve_ivp, scenario, chosen['rtol'],
                               chosen['atol'])[0])
    med_sim, med_ivp = statistics.median(sim_times), statistics.median(ivp_times)
    out = {
        'scenario': {'duration': scenario.duration, 'rate': scenario.plant.rate,
                     'steps': scenario.steps, 'substeps': scenario.plant.substeps},
        'reference': {'substeps': n_ref, 'seconds': t_ref,
                      'max_q_diff_half_substeps': ref_err},
        'simulate': {'seconds': sim_times, 'median_seconds': med_sim,
                     'max_q_error': err_sim, 'f_evals': 4 * scenario.plant.substeps
                     * scenario.steps},
        'solve_ivp': {'method': 'RK45', 'rtol': chosen['rtol'], 'atol': chosen['atol'],
                      'seconds': ivp_times, 'median_seconds': med_ivp,
                      'max_q_error': chosen['max_q_error'], 'f_evals': chosen['nfev'],
                      'tolerance_search': search},
        'ratio_solve_ivp_over_simulate_median': med_ivp / med_sim,
        'ratio_solve_ivp_over_simulate_best': min(ivp_times) / min(sim_times),
        'q_ref': q_ref,
    }
    log(f'    simulate median {med_sim:.2f} s (err {err_sim:.1e}), solve_ivp median '
        f'{med_ivp:.2f} s (err {chosen["max_q_error"]:.1e}): solve_ivp / simulate = '
        f'{med_ivp / med_sim:.2f}')
    return out


def sweep_lanes(scenario, size: int) -> Lanes:
    """Lay ``size`` lanes on a mass scale (0.5..2) x pulse (0..2 N m) grid."""
    n_pulse = max(1, int(round(np.sqrt(size / 4.0))))
    n_mass = size // n_pulse
    lanes, _, _ = Lanes.grid(scenario, mass_scale=np.linspace(0.5, 2.0, n_mass),
                             pulse_amplitude=np.linspace(0.0, 2.0, n_pulse))
    pad = size - len(lanes)
    if pad:
        lanes = lanes.take(np.concatenate([np.arange(len(lanes)), np.arange(pad)]))
    return lanes


def bench_batch(scenario, args, q_ref, log) -> dict:
    """Part (b): batched throughput, and accuracy of a one-substep lane."""
    runs = []
    short = replace(scenario, duration=args.batch_duration)
    for size in args.lanes:
        lanes = sweep_lanes(scenario, size)
        for substeps in args.batch_substeps:
            if substeps > 1 and size != args.lanes[len(args.lanes) // 2]:
                continue  # many substeps only at the middle lane count (time)
            for workers in args.workers:
                times = []
                for _ in range(args.batch_repeat):
                    seconds, res = timed(simulate_batch, short, lanes, substeps=substeps,
                                         settle=min(3.0, args.batch_duration / 2),
                                         workers=workers)
                    times.append(seconds)
                best, med = min(times), statistics.median(times)
                runs.append({'lanes': size, 'substeps': substeps, 'workers': workers,
                             'duration': short.duration, 'env_steps': res.env_steps,
                             'seconds': times, 'env_steps_per_s': res.env_steps / best,
                             'env_steps_per_s_median': res.env_steps / med})
                log(f'(b) B={size:6d} substeps={substeps:2d} workers={workers}: best '
                    f'{best:6.2f} s = {res.env_steps / best / 1e6:5.2f} M env-steps/s, '
                    f'median {res.env_steps / med / 1e6:5.2f} M/s ({len(times)} runs)')
    log('(b) accuracy: the paper lane with 1 RK4 substep over the whole run ...')
    one = Lanes.like(scenario, 1)
    settle = min(3.0, scenario.duration / 2)
    res = simulate_batch(scenario, one, substeps=1, record=True, settle=settle)
    q1 = res.series['q'][:, 0]
    sim = simulate(scenario)
    acc = {'substeps': 1, 'max_q_error_vs_reference': max_err(q1, q_ref),
           'max_q_diff_vs_simulate': max_err(q1, sim.q),
           'settle': settle,
           'max_e1_after_settle_diff_vs_simulate': float(np.max(np.abs(
               res.max_error_after_settle[0]
               - np.abs(sim.e1[sim.t >= settle]).max(axis=0))))}
    log(f'    1-substep lane: max |q - q_ref| = {acc["max_q_error_vs_reference"]:.2e} rad, '
        f'vs simulate {acc["max_q_diff_vs_simulate"]:.2e} rad')
    return {'runs': runs, 'accuracy': acc}


def plot(path, a, b) -> None:
    """Draw accuracy vs time for (a) and throughput vs lanes for (b) into ``path``."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(11.0, 4.2), layout='constrained')
    ax1, ax2 = fig.subplots(1, 2)
    if a is not None:
        s = a['solve_ivp']['tolerance_search']
        ax1.loglog([r['nfev'] for r in s], [r['max_q_error'] for r in s], 'o-',
                   label='solve_ivp RK45 per period (rtol labelled)')
        for r in s:
            ax1.annotate(f"{r['rtol']:.0e}", (r['nfev'], r['max_q_error']), fontsize=8)
        ax1.loglog([a['simulate']['f_evals']], [a['simulate']['max_q_error']], 's', ms=9,
                   label=f"simulate, RK4 x {a['scenario']['substeps']} substeps")
        ax1.set_xlabel('plant right-hand-side evaluations over the run (load-independent)')
        ax1.set_ylabel('max |q - q_ref| [rad]')
        ratio = a['ratio_solve_ivp_over_simulate_median']
        ax1.set_title(f'(a) paper scenario: accuracy vs work\nwall time at matched '
                      f'accuracy: solve_ivp / simulate = {ratio:.2f}', fontsize=10)
        ax1.legend(fontsize=8)
    if b is not None:
        for sub in sorted({r['substeps'] for r in b['runs']}):
            for w in sorted({r['workers'] for r in b['runs']}):
                rows = [r for r in b['runs'] if r['substeps'] == sub and r['workers'] == w]
                ax2.semilogx([r['lanes'] for r in rows],
                             [r['env_steps_per_s'] / 1e6 for r in rows], 'o-',
                             label=f'substeps {sub}, workers {w}')
        ax2.axhline(2.0, color='tab:red', ls='--', label='target 2 M/s')
        ax2.set_xlabel('lanes B')
        ax2.set_ylabel('M env-steps/s (best of the repeats)')
        ax2.set_title('(b) simulate_batch throughput', fontsize=10)
        ax2.legend(fontsize=8)
    fig.savefig(path, dpi=110)


def bench_versus(rev: str, rounds: int, log) -> dict:
    """
    Time the working tree against revision ``rev`` in alternating fresh processes.

    Each round runs ``core_timings.py`` once per tree, the order alternating between
    rounds; figures are the medians over the rounds, ratios are working tree / ``rev``.
    """
    import tempfile
    from bench_pingpong import export_revision
    trees = {'working tree': str(ROOT)}
    with tempfile.TemporaryDirectory(prefix='bench-core-') as tmp:
        trees[rev] = export_revision(rev, Path(tmp))
        rows = {name: [] for name in trees}
        for i in range(rounds):
            for name in (list(trees) if i % 2 == 0 else list(trees)[::-1]):
                line = subprocess.run([sys.executable, str(Path(__file__).with_name(
                    'core_timings.py')), trees[name]], check=True, capture_output=True,
                    text=True).stdout
                rows[name].append(json.loads(line))
                log(f'(v) round {i + 1} {name}: simulate {rows[name][-1]["simulate_s"]:.3f} s')

    def median(name, *path):
        values = []
        for row in rows[name]:
            for key in path:
                row = row[key]
            values.append(row)
        return statistics.median(values)

    figures = {'simulate_s': ('simulate_s',), 'simulate_cpu_s': ('simulate_cpu_s',)}
    for key in rows['working tree'][0]['per_call_us']:
        figures[f'{key}_us'] = ('per_call_us', key)
    for key in rows['working tree'][0]['batch_M_env_steps_per_s']:
        figures[f'batch_{key}_substeps_M_per_s'] = ('batch_M_env_steps_per_s', key)
    for key in rows['working tree'][0]['batch_M_env_steps_per_cpu_s']:
        figures[f'batch_{key}_substeps_M_per_cpu_s'] = ('batch_M_env_steps_per_cpu_s', key)
    for key in rows['working tree'][0].get('arm_lane_steps_per_s', {}):
        figures[f'panda_lanes_{key}_substeps_per_s'] = ('arm_lane_steps_per_s', key)
        figures[f'panda_lanes_{key}_substeps_per_cpu_s'] = ('arm_lane_steps_per_cpu_s', key)
    table = {}
    for label, path in figures.items():
        new, old = median('working tree', *path), median(rev, *path)
        table[label] = {'after': new, 'before': old, 'after_over_before': new / old}
        log(f'(v) {label:34s} before {old:9.3f}  after {new:9.3f}  after/before {new / old:.3f}')
    return {'rev': rev, 'rounds': rounds, 'medians': table, 'runs': rows}


def main(argv=None) -> int:
    """Parse arguments, run the parts, print, write JSON and the figure."""
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--config', default=str(ROOT / 'config' / 'paper.yaml'))
    p.add_argument('--part', choices=['a', 'b', 'all'], default='all')
    p.add_argument('--repeat', type=int, default=3, help='timed repeats in (a)')
    p.add_argument('--ref-substeps', type=int, default=200,
                   help='RK4 substeps per period of the reference run in (a)')
    p.add_argument('--tolerances', type=float, nargs='+',
                   default=[1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 1e-7, 1e-8],
                   help='solve_ivp rtol values to try, loosest first')
    p.add_argument('--atol-factor', type=float, default=1e-2, help='atol = rtol x this')
    p.add_argument('--lanes', type=int, nargs='+', default=[1024, 4096, 16384])
    p.add_argument('--batch-substeps', type=int, nargs='+', default=[1, 10])
    p.add_argument('--workers', type=int, nargs='+', default=[1, 2])
    p.add_argument('--batch-duration', type=float, default=1.0,
                   help='sim time of each throughput run [s]')
    p.add_argument('--batch-repeat', type=int, default=3,
                   help='runs per throughput figure (best and median are reported)')
    p.add_argument('--duration', type=float, help='override the scenario duration [s]')
    p.add_argument('--out', default=str(ROOT / 'bench' / 'results'))
    p.add_argument('--versus', metavar='REV',
                   help='instead of (a) and (b): time the working tree against git revision '
                        'REV (simulate, its per-step parts, the batch), alternating fresh '
                        'processes; writes core_versus.json')
    p.add_argument('--rounds', type=int, default=3, help='rounds of --versus')
    args = p.parse_args(argv)
    scenario = bench_scenario(args)
    info = machine()
    log(f"machine: {info['nproc']} CPUs, {info['cpu_model']}, Python {info['python']}, "
        f"numpy {info['numpy']}, scipy {info['scipy']}, load {info['loadavg_start']}")
    result = {'command': ' '.join([Path(sys.executable).name, *sys.argv]),
              'machine': info, 'config': args.config}
    if args.versus:
        result['versus'] = bench_versus(args.versus, args.rounds, log)
        info['loadavg_end'] = list(os.getloadavg())
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / 'core_versus.json').write_text(json.dumps(result, indent=2) + '\n')
        log(f"wrote {out / 'core_versus.json'}")
        return 0
    a = b = None
    q_ref = None
    if args.part in ('a', 'all'):
        a = bench_simulate(scenario, args, log)
        q_ref = a.pop('q_ref')
        result['simulate_vs_solve_ivp'] = a
    if args.part in ('b', 'all'):
        if q_ref is None:
            log(f'(b) reference: simulate with {args.ref_substeps} RK4 substeps ...')
            q_ref = simulate(with_substeps(scenario, args.ref_substeps)).q
        b = bench_batch(scenario, args, q_ref, log)
        result['batch'] = b
    info['loadavg_end'] = list(os.getloadavg())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'core.json').write_text(json.dumps(result, indent=2) + '\n')
    plot(out / 'core.png', a, b)
    log(f"wrote {out / 'core.json'} and {out / 'core.png'}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
