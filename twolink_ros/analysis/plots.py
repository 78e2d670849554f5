"""
The paper's Figs. 5-11 and the controller comparison, from a ``SimResult``.

Drawn with matplotlib's object API (``matplotlib.figure.Figure``) and saved through the
Agg canvas, so no pyplot state or interactive backend is touched. Every function takes
a run and returns a Figure; ``write_figures`` saves the whole set as PNG.

Axes carry units: time in s, joint angles and errors in rad, torques in N m, task-space
positions in m (x along gravity, y across, the paper's frame), the estimation MSE in
(N m)^2. Reference signals are dashed black, measured ones solid.
"""

from pathlib import Path
from typing import Callable, Dict, List, Mapping, Optional, Sequence

from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter
import numpy as np

from twolink_ros.analysis import paper
from twolink_ros.analysis.tables import OutputError
from twolink_ros.core.simulation import SimResult

REF_STYLE = {'color': 'black', 'linestyle': '--', 'linewidth': 1.2}
JOINT_COLORS = ('tab:blue', 'tab:red', 'tab:green', 'tab:purple', 'tab:brown', 'tab:pink',
                'tab:olive', 'tab:cyan', 'tab:gray')
PULSE_STYLE = {'color': 'tab:orange', 'alpha': 0.25, 'linewidth': 0}
DPI = 150
# Zoom of Figs. 10-11 around the disturbance onset [s]: before, after.
ZOOM = (0.5, 2.5)


def _new(nrows: int, ncols: int, title: str, size=(7.5, 5.5), **kw):
    fig = Figure(figsize=size, layout='constrained')
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    fig.suptitle(title, fontsize=11)
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    return fig, axes


def _color(j: int) -> str:
    return JOINT_COLORS[j % len(JOINT_COLORS)]


def _sub(j: int) -> str:
    return '(' + 'abcdefghijklmnopqrstuvwxyz'[j] + ')'


def _rows(joints, per_row=2.75, extra=0.0):
    """Return the height of a figure with one row of panels per joint (5.5 in for two)."""
    return max(5.5, per_row * len(joints) + extra)


def _paper(result: SimResult, values):
    """Return the paper's per-joint figure, or None for every joint of another arm."""
    return values if result.arm == 'paper' else (None,) * result.q.shape[1]


def _track(ax, t, actual, desired, j: int, what: str = 'q'):
    """Actual (thick, light, below) and desired (dashed black, on top) of joint j."""
    ax.plot(t, actual, color=_color(j), linewidth=2.4, alpha=0.7,
            label=f'actual ${what}_{j + 1}$')
    ax.plot(t, desired, **REF_STYLE, label=f'desired ${what}_{{d{j + 1}}}$')


def _mark_disturbance(ax, dist: Optional[paper.DisturbanceWindow], label: bool = True):
    if dist is None:
        return
    # A pulse of a few ms would be invisible as a span: draw at least a line.
    ax.axvspan(dist.start, dist.start + dist.width, **PULSE_STYLE,
               label=f'disturbance ({dist.width:g} s)' if label else None)
    ax.axvline(dist.start, color='tab:orange', linewidth=0.8)


def fig05_tracking(result: SimResult, joints: Sequence[str]) -> Figure:
    """Fig. 5: q_1 .. q_n and their references q_d vs time [rad]."""
    arm = 'the two-link arm' if result.arm == 'paper' else f'{len(joints)} joints'
    fig, axes = _new(len(joints), 1, f'Fig. 5  Trajectory tracking of {arm}', sharex=True,
                     size=(7.5, _rows(joints)))
    for j, joint in enumerate(joints):
        ax = axes[j, 0]
        _track(ax, result.t, result.q[:, j], result.q_d[:, j], j)
        _mark_disturbance(ax, paper.find_disturbance(result))
        ax.set_ylabel(f'$q_{j + 1}$ [rad]')
        ax.set_title(f'{_sub(j)} {joint}', loc='left', fontsize=10)
        ax.legend(loc='upper right', fontsize=8)
    axes[-1, 0].set_xlabel('time t [s]')
    return fig


def fig06_torque(result: SimResult, joints: Sequence[str]) -> Figure:
    """
    Fig. 6: control torques tau_1, tau_2 [N m] vs time; inset without the first 0.5 s.

    The first control step meets the full velocity error dq_d(0) and gives a spike that
    flattens the rest of the curve, so each panel's y range is set by the torque after
    0.05 s and the spike is marked by its value.
    """
    fig, axes = _new(len(joints), 1, 'Fig. 6  Actuated torque in the joint space (control '
                     'signal)', sharex=True, size=(7.5, _rows(joints)))
    dist = paper.find_disturbance(result)
    late = result.t >= min(0.05, result.t[-1])
    for j, joint in enumerate(joints):
        ax = axes[j, 0]
        tau = result.tau[:, j]
        ax.plot(result.t, tau, color=_color(j), linewidth=1.0,
                label=f'$\\tau_{j + 1}$ (command)')
        _mark_disturbance(ax, dist)
        lo, hi = float(np.min(tau[late])), float(np.max(tau[late]))
        pad = 0.15 * max(hi - lo, 1e-3)
        ax.set_ylim(lo - pad, hi + pad)
        k = int(np.argmax(np.abs(tau)))
        title = f'{_sub(j)} {joint}'
        if not lo - pad <= tau[k] <= hi + pad:
            title += f'  (off scale: first-step peak {tau[k]:.3g} N m at {result.t[k]:.3g} s)'
        ax.set_ylabel(f'$\\tau_{j + 1}$ [N m]')
        ax.set_title(title, loc='left', fontsize=10)
        ax.legend(loc='best', fontsize=8)
    axes[-1, 0].set_xlabel('time t [s]')
    return fig


def _error_panel(ax, result, j, evaluation: paper.Evaluation, regime: paper.RegimeResult,
                 paper_max: Optional[float], color, where: str = ''):
    e = result.e1[:, j]
    ax.plot(result.t, e, color=color, linewidth=1.0,
            label=f'error $q_{j + 1} - q_{{d{j + 1}}}$')
    tol = evaluation.tolerance
    ax.axhspan(-tol, tol, color='tab:green', alpha=0.12, linewidth=0,
               label=f'$\\pm${tol:g} rad (convergence band)')
    m = regime.metrics.joints[j]
    sel = (result.t >= regime.window[0]) & (result.t <= regime.window[1])
    k = np.nonzero(sel)[0][np.argmax(np.abs(e[sel]))]
    ax.plot(result.t[k], e[k], 'o', color='black', markersize=4,
            label=f'max |e|{where} {m.max_abs_error:.3g} rad at {result.t[k]:.3g} s')
    if paper_max is not None:
        ax.axhline(paper_max, color='gray', linestyle=':', linewidth=1.0,
                   label=f'paper max {paper_max:g} rad')
        ax.axhline(-paper_max, color='gray', linestyle=':', linewidth=1.0)
    if np.isfinite(m.convergence_time) and m.convergence_time > result.t[0]:
        ax.axvline(m.convergence_time, color='tab:green', linestyle='--', linewidth=0.8,
                   label=f'settled at {m.convergence_time:.3g} s')


def fig07_errors(result: SimResult, joints: Sequence[str],
                 evaluation: Optional[paper.Evaluation] = None) -> Figure:
    """
    Fig. 7: tracking errors e = q - q_d [rad], max and convergence of the undisturbed part.

    The paper's maximum (dotted) and our convergence band |e| < tolerance are drawn for
    comparison; maxima and convergence times are those of the "without disturbance"
    window (before the disturbance), which is where the figure is shown.
    """
    evaluation = evaluation or paper.evaluate(result, joints)
    regime = evaluation.without
    fig, axes = _new(len(joints), 1, 'Fig. 7  Trajectory tracking errors in joint space',
                     sharex=True, size=(7.5, _rows(joints)))
    paper_max = _paper(result, paper.PAPER_WITHOUT.max_abs_error)
    for j, joint in enumerate(joints):
        ax = axes[j, 0]
        where = ' before disturbance' if evaluation.disturbance is not None else ''
        _error_panel(ax, result, j, evaluation, regime, paper_max[j], _color(j), where)
        _mark_disturbance(ax, evaluation.disturbance)
        ax.set_ylabel(f'$q_{j + 1} - q_{{d{j + 1}}}$ [rad]')
        ax.set_title(f'{_sub(j)} {joint}', loc='left', fontsize=10)
        ax.legend(loc='upper right', fontsize=7, ncol=2)
        _fit_errors(ax, result.e1[:, j], paper_max[j])
    axes[-1, 0].set_xlabel('time t [s]')
    return fig


def _fit_errors(ax, e, paper_max):
    top = 1.6 * max(float(np.max(np.abs(e))), paper_max or 0.0)
    ax.set_ylim(-top, top)


def fig08_task_space(result: SimResult, joints: Sequence[str]) -> Figure:
    """
    Fig. 8: tip path in task space, actual vs desired [m], and the tip error [mm].

    The paper arm's frame: x along gravity, y across it, angles from x (q = 0 hangs
    down). The path is drawn with y to the right and x downwards, so the picture shows
    the arm as it hangs, with equal scales on both axes. For an arm of a URDF the path is
    the x-y projection of the 3-D tip; the error is the 3-D distance.
    """
    fig, axes = _new(2, 1, 'Fig. 8  Trajectory tracking in the operating space of the '
                     'end-effector', size=(7.5, 6.5))
    ax, ax_err = axes[0, 0], axes[1, 0]
    # The paper's plane is drawn as the arm hangs (y right, x down); the tip of an arm
    # of a URDF is projected on its base's x-y plane, seen from above.
    across, down = (1, 0) if result.arm == 'paper' else (0, 1)
    tip, tip_d = result.tip, result.tip_d
    ax.plot(tip[:, across], tip[:, down], color='tab:blue', linewidth=2.4, alpha=0.7,
            label='actual tip $p$')
    ax.plot(tip_d[:, across], tip_d[:, down], **REF_STYLE, label='desired tip $p_d$')
    ax.plot(tip[0, across], tip[0, down], 's', color='tab:green', markersize=5,
            label=f'start (t = {result.t[0]:g} s)')
    ax.plot(tip[-1, across], tip[-1, down], 'o', color='tab:blue', markersize=4,
            label=f'end (t = {result.t[-1]:.3g} s)')
    ax.set_aspect('equal', adjustable='datalim')
    if result.arm == 'paper':
        ax.invert_yaxis()
        ax.set_xlabel('y [m]')
        ax.set_ylabel('x (along gravity, down) [m]')
    else:
        ax.set_xlabel('x of the base frame, seen from above [m]')
        ax.set_ylabel('y [m]')
    ax.set_title('(a) tip path', loc='left', fontsize=10)
    ax.legend(loc='lower center', fontsize=8, ncol=2)
    err = 1e3 * np.linalg.norm(result.tip - result.tip_d, axis=1)
    ax_err.plot(result.t, err, color='tab:purple', linewidth=1.0, label='$|p - p_d|$')
    _mark_disturbance(ax_err, paper.find_disturbance(result))
    ax_err.set_xlabel('time t [s]')
    ax_err.set_ylabel('tip position error [mm]')
    ax_err.set_title('(b) task-space error', loc='left', fontsize=10)
    ax_err.legend(loc='upper right', fontsize=8)
    return fig


def fig09_phi_hat_mse(result: SimResult, joints: Sequence[str]) -> Figure:
    """
    Fig. 9: MSE of the estimate phi_hat [(N m)^2], log scale; phi and phi_hat [N m].

    The MSE is the mean over joints of (phi - phi_hat)^2 at each instant, phi being the
    plant's true lumped disturbance; the paper's reported range is drawn dotted.
    """
    fig, axes = _new(1 + len(joints), 1, 'Fig. 9  Mean square error of the estimate '
                     '$\\hat\\varphi(q, \\dot q)$', size=(7.5, _rows(joints, 2.25, 2.5)),
                     sharex=True, height_ratios=(1.4, *(1,) * len(joints)))
    mse = paper.phi_hat_mse(result)
    floor = 1e-12
    ax = axes[0, 0]
    ax.semilogy(result.t, np.maximum(mse, floor), color='tab:blue', linewidth=1.0,
                label='MSE $\\frac{1}{2}\\sum_i(\\varphi_i - \\hat\\varphi_i)^2$')
    lo, hi = paper.PAPER_PHI_HAT_MSE if result.arm == 'paper' else (np.inf, 0.0)
    if result.arm == 'paper':
        ax.axhline(hi, color='gray', linestyle=':', label=f'paper max {hi:g}')
        ax.axhline(lo, color='gray', linestyle='-.', label=f'paper min {lo:g}')
    _mark_disturbance(ax, paper.find_disturbance(result))
    finite = mse[np.isfinite(mse) & (mse > 0)]
    if finite.size:
        ax.set_ylim(max(min(finite.min(), lo) / 5, floor), max(finite.max(), hi) * 5)
    ax.set_ylabel('MSE [(N m)$^2$]')
    ax.set_title('(a) estimation error', loc='left', fontsize=10)
    ax.legend(loc='upper right', fontsize=7, ncol=2)
    for j, joint in enumerate(joints):
        ax = axes[j + 1, 0]
        ax.plot(result.t, result.phi[:, j], **REF_STYLE, label=f'true $\\varphi_{j + 1}$')
        ax.plot(result.t, result.phi_hat[:, j], color=_color(j), linewidth=1.0,
                label=f'estimate $\\hat\\varphi_{j + 1}$')
        ax.set_ylabel(f'$\\varphi_{j + 1}$ [N m]')
        ax.set_title(f'{_sub(j + 1)} {joint}', loc='left', fontsize=10)
        ax.legend(loc='upper right', fontsize=8)
    axes[-1, 0].set_xlabel('time t [s]')
    return fig


def _zoom_window(result: SimResult, dist: paper.DisturbanceWindow):
    return (max(dist.start - ZOOM[0], result.t[0]),
            min(dist.start + dist.width + ZOOM[1], result.t[-1]))


def fig10_disturbance_tracking(result: SimResult, joints: Sequence[str]) -> Optional[Figure]:
    """
    Fig. 10: tracking with the disturbance [rad]: full run (left), zoom on it (right).

    None if the run has no disturbance.
    """
    dist = paper.find_disturbance(result)
    if dist is None:
        return None
    fig, axes = _new(len(joints), 2, 'Fig. 10  Trajectory tracking under external '
                     'disturbance', size=(10, _rows(joints)), width_ratios=(1.6, 1))
    lo, hi = _zoom_window(result, dist)
    zoom = (result.t >= lo - 1e-9) & (result.t <= hi + 1e-9)
    for j, joint in enumerate(joints):
        for c, sel in enumerate((slice(None), zoom)):
            ax = axes[j, c]
            _track(ax, result.t[sel], result.q[sel, j], result.q_d[sel, j], j)
            _mark_disturbance(ax, dist)
            ax.set_ylabel(f'$q_{j + 1}$ [rad]')
        axes[j, 0].set_title(f'{_sub(2 * j)} {joint}, full run', loc='left', fontsize=10)
        axes[j, 1].set_title(f'{_sub(2 * j + 1)} {joint}, zoom {lo:.3g}-{hi:.3g} s',
                             loc='left', fontsize=10)
        axes[j, 0].legend(loc='upper right', fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel('time t [s]')
    return fig


def fig11_disturbance_errors(result: SimResult, joints: Sequence[str],
                             evaluation: Optional[paper.Evaluation] = None
                             ) -> Optional[Figure]:
    """
    Fig. 11: tracking errors with the disturbance [rad]: full run, zoom on the pulse.

    The maximum marked in the full run is that of the whole run (the paper's "with
    disturbance" figure); in the zoom it is the maximum after the onset. None if the
    run has no disturbance.
    """
    evaluation = evaluation or paper.evaluate(result, joints)
    dist = evaluation.disturbance
    if dist is None:
        return None
    fig, axes = _new(len(joints), 2, 'Fig. 11  Tracking errors under external disturbance',
                     size=(10, _rows(joints)), width_ratios=(1.6, 1))
    lo, hi = _zoom_window(result, dist)
    paper_max = _paper(result, paper.PAPER_WITH.max_abs_error)
    for j, joint in enumerate(joints):
        ax = axes[j, 0]
        _error_panel(ax, result, j, evaluation, evaluation.with_, paper_max[j], _color(j))
        _mark_disturbance(ax, dist)
        _fit_errors(ax, result.e1[:, j], paper_max[j])
        ax.legend(loc='upper right', fontsize=6, ncol=2)
        ax.set_title(f'{_sub(2 * j)} {joint}, full run', loc='left', fontsize=10)
        ax = axes[j, 1]
        _error_panel(ax, result, j, evaluation, evaluation.after, None, _color(j),
                     ' after onset')
        _mark_disturbance(ax, dist, label=False)
        ax.set_xlim(lo, hi)
        zoom = (result.t >= lo - 1e-9) & (result.t <= hi + 1e-9)
        top = 1.6 * max(float(np.max(np.abs(result.e1[zoom, j]))), evaluation.tolerance)
        ax.set_ylim(-top, top)
        ax.legend(loc='upper right', fontsize=6)
        ax.set_title(f'{_sub(2 * j + 1)} {joint}, after the onset', loc='left', fontsize=10)
        for a in axes[j]:
            a.set_ylabel(f'$q_{j + 1} - q_{{d{j + 1}}}$ [rad]')
    for ax in axes[-1]:
        ax.set_xlabel('time t [s]')
    return fig


# File stem -> figure function; functions that need the evaluation take it as keyword.
FIGURES: Dict[str, Callable] = {
    'fig05_tracking': fig05_tracking,
    'fig06_torque': fig06_torque,
    'fig07_errors': fig07_errors,
    'fig08_task_space': fig08_task_space,
    'fig09_phi_hat_mse': fig09_phi_hat_mse,
    'fig10_disturbance_tracking': fig10_disturbance_tracking,
    'fig11_disturbance_errors': fig11_disturbance_errors,
}
_NEEDS_EVALUATION = ('fig07_errors', 'fig11_disturbance_errors')


def save(fig: Figure, path) -> Path:
    """Save ``fig`` as PNG at ``path``; OutputError naming the file on failure."""
    path = Path(path)
    try:
        fig.savefig(path, dpi=DPI)
    except OSError as err:
        raise OutputError(f'{path}: cannot write ({err.strerror or err})') from None
    return path


def write_figures(result: SimResult, out_dir, joints: Sequence[str] = ('joint1', 'joint2'),
                  evaluation: Optional[paper.Evaluation] = None) -> List[Path]:
    """
    Write Figs. 5-11 of ``result`` as ``<out_dir>/figNN_<name>.png``; return the paths.

    Figs. 10-11 are skipped when the run has no disturbance.
    """
    evaluation = evaluation or paper.evaluate(result, joints)
    paths = []
    for stem, func in FIGURES.items():
        kw = {'evaluation': evaluation} if stem in _NEEDS_EVALUATION else {}
        fig = func(result, joints, **kw)
        if fig is not None:
            paths.append(save(fig, Path(out_dir) / f'{stem}.png'))
    return paths


def comparison_figure(results: Mapping[str, SimResult], stats: Mapping[str, dict],
                      joints: Sequence[str] = ('joint1', 'joint2'),
                      settle: float = 0.0) -> Figure:
    """
    Draw the controllers side by side: errors vs time, error and torque figures as bars.

    ``stats[label]`` holds per-joint lists (one value per joint): 'max_abs_error',
    'rms_after' [rad], 'peak_torque' [N m], 'torque_variation' [N m/s]; ``settle`` [s]
    is the start of the window after convergence, shaded out in the error panels.
    """
    # The error panels two per row, one per joint (the paper's arm: one row), then the bars.
    rows = (len(joints) + 1) // 2
    fig = Figure(figsize=(11, 3.75 * (rows + 1)), layout='constrained')
    axes = fig.subplots(rows + 1, 2)
    if len(joints) % 2:
        axes[rows - 1, 1].set_visible(False)
    fig.suptitle('ABSMC and baselines on the same scenario', fontsize=11)
    labels = list(results)
    for j, joint in enumerate(joints):
        ax = axes[j // 2, j % 2]
        for label in labels:
            r = results[label]
            ax.plot(r.t, r.e1[:, j], linewidth=1.0, label=label)
        if settle > 0:
            ax.axvspan(results[labels[0]].t[0], settle, color='gray', alpha=0.1, linewidth=0,
                       label=f'transient (< {settle:g} s)')
        _mark_disturbance(ax, paper.find_disturbance(results[labels[0]]))
        ax.set_xlabel('time t [s]')
        ax.set_ylabel(f'$q_{j + 1} - q_{{d{j + 1}}}$ [rad]')
        ax.set_title(f'{_sub(j)} tracking error, {joint}', loc='left', fontsize=10)
        ax.grid(True, alpha=0.3)
    handles, names = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, names, loc='outside lower center', ncol=min(len(names), 7),
               fontsize=8)
    x = np.arange(len(labels))
    width = 0.8 / (2 * len(joints))

    def _bars(ax, keys, unit, title, sub, log):
        for i, (key, name) in enumerate(keys):
            for j, joint in enumerate(joints):
                vals = [stats[label][key][j] for label in labels]
                off = (i * len(joints) + j - (len(keys) * len(joints) - 1) / 2) * width
                ax.bar(x + off, vals, width, label=f'{name}, {joint}',
                       hatch='//' if i else None, alpha=0.85,
                       color=_color(j), edgecolor='black', linewidth=0.5)
        ax.set_xticks(x, labels, rotation=15)
        if log:
            ax.set_yscale('log')
            ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_ylabel(unit)
        ax.set_title(f'{sub} {title}', loc='left', fontsize=10)
        ax.grid(True, axis='y', alpha=0.3, which='both')
        ax.legend(fontsize=7)
    _bars(axes[rows, 0], (('max_abs_error', 'max |e|'),
                          ('rms_after', f'RMS e after {settle:g} s')),
          'error [rad]', 'tracking error (log scale)', _sub(len(joints)), True)
    _bars(axes[rows, 1], (('peak_torque', 'peak |tau| [N m]'),
                          ('torque_variation', 'torque variation [N m/s]')),
          'N m  |  N m/s', 'peak torque and chattering', _sub(len(joints) + 1), False)
    return fig
