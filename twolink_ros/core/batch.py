"""
Vectorized closed loop over a batch of scenario variants, for robustness sweeps.

Every lane is the base ``Scenario`` with its own

- controller-model mass scale (mass error: the controller's masses and inertias times
  the scale, on top of the config's own ``model.mass_scale``),
- joint-torque pulse amplitude [N m] per joint (start and width from the config),
- viscous and Coulomb friction scales of the plant (times the config's F_v, F_s),
- ABSMC adaptation gain k2.

The model, the disturbance semantics and the sampled-data loop are those of
``simulation.simulate``: at t_k = k * period the reference and disturbance are sampled,
the controller computes tau_k from the state at t_k, and the plant integrates to t_{k+1}
by RK4 holding tau_k and the disturbance. The torque is saturated at the controller's
``torque_limit`` (when the config has one) and ABSMC skips adaptation over a saturated
period, as ``Controller.update`` does. All lanes advance together as NumPy arrays of
shape (2, B) (joint, lane), so one Python step serves B scenarios.

Only running metrics are kept unless ``record=True`` (memory n x B x 2 per series).
The reference is shared by all lanes; so are the non-pulse parts of the disturbance.
"""

from contextlib import contextmanager
import ctypes
from dataclasses import dataclass, field, replace
import itertools
import multiprocessing
import os
import signal
import threading
from typing import Callable, Dict, Optional, Tuple

import numpy as np

from twolink_ros.core.config import Scenario
from twolink_ros.core.controllers import GAINS
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.model import Friction

LANE_FIELDS = ('mass_scale', 'pulse_amplitude', 'viscous_scale', 'coulomb_scale', 'k2')


def _lane_array(name: str, value, size: int, minimum: float, strict: bool) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.shape != (size,):
        raise ConfigError(f'{name}: expected {size} values, got shape {arr.shape}')
    bad = ~np.isfinite(arr) | ((arr <= minimum) if strict else (arr < minimum))
    if bad.any():
        bound = '> 0' if strict else '>= 0'
        raise ConfigError(f'{name}: every value must be finite and {bound}, '
                          f'got {float(arr[bad][0])}')
    return arr


@dataclass(frozen=True)
class Lanes:
    """
    Per-lane variations of a base scenario; B lanes.

    ``mass_scale`` (B,) controller-model mass and inertia factor (> 0);
    ``pulse_amplitude`` (B, 2) joint pulse amplitude [N m];
    ``viscous_scale``, ``coulomb_scale`` (B,) plant friction factors (>= 0);
    ``k2`` (B,) ABSMC adaptation gain (> 0).
    """

    mass_scale: np.ndarray
    pulse_amplitude: np.ndarray
    viscous_scale: np.ndarray
    coulomb_scale: np.ndarray
    k2: np.ndarray

    def __post_init__(self):
        size = np.size(self.mass_scale)
        object.__setattr__(self, 'mass_scale',
                           _lane_array('mass_scale', self.mass_scale, size, 0.0, True))
        amp = np.array(self.pulse_amplitude, dtype=float)
        if amp.shape != (size, 2) or not np.all(np.isfinite(amp)):
            raise ConfigError(f'pulse_amplitude: expected ({size}, 2) finite values, '
                              f'got shape {amp.shape}')
        object.__setattr__(self, 'pulse_amplitude', amp)
        for name in ('viscous_scale', 'coulomb_scale'):
            object.__setattr__(self, name,
                               _lane_array(name, getattr(self, name), size, 0.0, False))
        object.__setattr__(self, 'k2', _lane_array('k2', self.k2, size, 0.0, True))

    def __len__(self) -> int:
        """Count the lanes (B)."""
        return self.mass_scale.size

    @classmethod
    def like(cls, scenario: Scenario, size: int = 1, **values) -> 'Lanes':
        """
        Make ``size`` lanes equal to ``scenario``, fields overridden by ``values``.

        Each value is a scalar or one value per lane, (B,); ``pulse_amplitude`` is a
        scalar (both joints), (2,) (per joint) or (B, 2), broadcast to every lane.
        """
        unknown = set(values) - set(LANE_FIELDS)
        if unknown:
            raise ConfigError(f'lanes: unknown field {sorted(unknown)[0]!r}')
        base = {'mass_scale': 1.0, 'viscous_scale': 1.0, 'coulomb_scale': 1.0,
                'pulse_amplitude': scenario.disturbance.torque.pulse.amplitude,
                'k2': scenario.controller.absmc.k2}
        base.update(values)
        out = {}
        for name in LANE_FIELDS:
            shape = (size, 2) if name == 'pulse_amplitude' else (size,)
            value = np.asarray(base[name], dtype=float)
            try:
                out[name] = np.broadcast_to(value, shape).copy()
            except ValueError:
                raise ConfigError(f'{name}: cannot fit shape {value.shape} to {shape}') from None
        return cls(**out)

    @classmethod
    def grid(cls, scenario: Scenario, **axes) -> Tuple['Lanes', Tuple[str, ...], tuple]:
        """
        Make lanes on the Cartesian product of 1-D ``axes`` (field -> values).

        The first axis varies slowest.

        ``pulse_amplitude`` values are scalars applied to both joints. Returns the lanes,
        the axis names and the grid shape (lane i is ``np.unravel_index(i, shape)``).
        """
        names = tuple(axes)
        values = [np.atleast_1d(np.asarray(axes[n], dtype=float)) for n in names]
        for name, vals in zip(names, values):
            if vals.ndim != 1 or vals.size == 0:
                raise ConfigError(f'{name}: expected a non-empty list of values')
        shape = tuple(v.size for v in values)
        combos = np.array(list(itertools.product(*values)), dtype=float).reshape(-1, len(names))
        columns = {name: combos[:, i] for i, name in enumerate(names)}
        if 'pulse_amplitude' in columns:
            columns['pulse_amplitude'] = np.repeat(columns['pulse_amplitude'][:, None], 2, 1)
        return cls.like(scenario, size=combos.shape[0], **columns), names, shape

    def scenario(self, base: Scenario, i: int) -> Scenario:
        """Return the ordinary ``Scenario`` that lane ``i`` simulates (for ``simulate``)."""
        fr = base.plant.friction
        friction = Friction(tuple(self.viscous_scale[i] * np.asarray(fr.viscous)),
                            tuple(self.coulomb_scale[i] * np.asarray(fr.coulomb)))
        ctrl = base.controller
        controller = replace(ctrl, model=ctrl.model.with_mass_scale(self.mass_scale[i]),
                             absmc=replace(ctrl.absmc, k2=float(self.k2[i])))
        torque = base.disturbance.torque
        torque = replace(torque, pulse=replace(
            torque.pulse, amplitude=tuple(self.pulse_amplitude[i])))
        return replace(base, plant=replace(base.plant, friction=friction),
                       controller=controller,
                       disturbance=replace(base.disturbance, torque=torque))

    def take(self, index) -> 'Lanes':
        """Return a subset of the lanes (slice or index array)."""
        return Lanes(**{name: getattr(self, name)[index] for name in LANE_FIELDS})


@dataclass
class BatchResult:
    """
    Metrics per lane, each (B, 2) (joint last) unless noted; errors in rad, torque N m.

    ``max_abs_error``: max |e1| over the run; ``max_error_after_settle`` and
    ``rms_error_after_settle``: over t >= ``settle``; ``convergence_time`` [s]: first
    time after which |e1| < ``tolerance`` (inf if never), as ``metrics.convergence_time``;
    ``peak_torque``: max |tau| over the run (after saturation);
    ``saturated_fraction``: share of control periods with the torque at its limit;
    ``torque_variation`` [N m/s]: sum |tau_k+1 - tau_k| over the run per second
    (chattering), as ``metrics.compute_metrics``;
    ``phi_hat_final``: last estimate; ``finite`` (B,): the state stayed finite.
    With ``record``: ``t`` (n,) and ``q``, ``v``, ``tau``, ``phi_hat``, ``e1`` of shape
    (n, B, 2).
    """

    lanes: Lanes
    controller: str
    substeps: int
    settle: float
    tolerance: float
    max_abs_error: np.ndarray
    max_error_after_settle: np.ndarray
    rms_error_after_settle: np.ndarray
    convergence_time: np.ndarray
    peak_torque: np.ndarray
    saturated_fraction: np.ndarray
    torque_variation: np.ndarray
    phi_hat_final: np.ndarray
    finite: np.ndarray
    steps: int
    series: Dict[str, np.ndarray] = field(default_factory=dict)

    def tracking_ok(self, threshold: float) -> np.ndarray:
        """
        Flag the lanes that track, (B,) bool.

        True where the state stayed finite and both joints' max |e1| after ``settle``
        is at most ``threshold`` [rad].
        """
        err = np.where(np.isfinite(self.max_error_after_settle),
                       self.max_error_after_settle, np.inf)
        return self.finite & np.all(err <= threshold, axis=1)

    @property
    def env_steps(self) -> int:
        """Control periods simulated, summed over all lanes (B x steps)."""
        return len(self.lanes) * self.steps


class _Shared:
    """
    Per-step inputs common to all lanes, for steps k0 <= k < k1 (index j = k - k0).

    Reference and non-pulse disturbance. The loop makes one window of ``SHARED_WINDOW``
    steps at a time, so its memory does not grow with the run length.
    """

    def __init__(self, scenario: Scenario, k0: int, k1: int):
        period_ns = scenario.plant.period_ns
        self.k0, self.k1 = k0, k1
        n = k1 - k0
        self.t = np.array([_t(k, period_ns) for k in range(k0, k1)], dtype=float)
        refs = [scenario.reference.sample(tk) for tk in self.t]
        self.q_d = np.array([r.q for r in refs], dtype=float).reshape(n, 2)
        self.v_d = np.array([r.v for r in refs], dtype=float).reshape(n, 2)
        self.a_d = np.array([r.a for r in refs], dtype=float).reshape(n, 2)
        torque, tip = scenario.disturbance.torque, scenario.disturbance.tip
        others = [torque.impulse.value(tk) + torque.step.value(tk) + torque.sine.value(tk)
                  + torque.noise.value(tk) for tk in self.t]
        self.tau_d_others = np.array(others, dtype=float).reshape(n, 2)
        pulse = torque.pulse
        self.pulse_on = np.array([pulse.start <= tk < pulse.start + pulse.width
                                  for tk in self.t])
        self.tip = np.array([tip.value(tk) for tk in self.t], dtype=float).reshape(n, 2)


SHARED_WINDOW = 4096


def _t(k, period_ns: int):
    """Time of step k [s] (int or int array), as ``simulation.stamp_ns`` stamps it."""
    return k * period_ns * 1e-9


def simulate_batch(scenario: Scenario, lanes: Lanes, controller: Optional[str] = None,
                   substeps: Optional[int] = None, settle: float = 3.0,
                   tolerance: float = 0.005, duration: Optional[float] = None,
                   record: bool = False, workers: int = 1,
                   progress: Optional[Callable[[int, int], None]] = None) -> BatchResult:
    """
    Run all ``lanes`` of ``scenario`` together and return their metrics.

    Parameters
    ----------
    scenario : Scenario
        The base scenario (plant, reference, disturbance, controller gains).
    lanes : Lanes
        Per-lane variations, B lanes.
    controller : str, optional
        Law to run (default: the scenario's): absmc, computed_torque, smc or
        pd_gravity. ``k2`` only affects absmc.
    substeps : int, optional
        RK4 substeps per control period (default: the scenario's). Fewer is faster;
        the error this adds is measured in bench/bench_core.py.
    settle : float
        Start [s] of the window of the "after settle" metrics.
    tolerance : float
        Convergence tolerance [rad] of ``convergence_time``.
    duration : float, optional
        Run length [s] (default: the scenario's).
    record : bool
        Keep the full series (memory n x B x 2 x 8 bytes per series).
    workers : int
        Processes to split the lanes over (fork; where fork is unavailable, and with
        ``record``, everything runs in this process).
    progress : callable, optional
        ``progress(k, n)`` every 200 steps (from this process only).

    Returns
    -------
    BatchResult
        Metrics per lane (and the series with ``record``).

    """
    kind = scenario.controller.kind if controller is None else controller
    if kind not in GAINS:
        raise ConfigError(f'controller: must be one of {sorted(GAINS)}, got {kind!r}')
    if duration is not None:
        scenario = replace(scenario, duration=duration)
    substeps = scenario.plant.substeps if substeps is None else substeps
    if int(substeps) != substeps or substeps < 1:
        raise ConfigError(f'substeps: must be an integer >= 1, got {substeps}')
    pulse = scenario.disturbance.torque.pulse
    if np.any(lanes.pulse_amplitude) and pulse.width < 1.0 / scenario.plant.rate:
        raise ConfigError(f'disturbance.torque.pulse.width: {pulse.width} s is shorter than '
                          'the control period and would not be seen')
    if workers > 1 and len(lanes) > 1 and not record and _can_fork():
        return _run_parallel(scenario, lanes, kind, int(substeps), settle, tolerance,
                             workers, progress)
    with np.errstate(all='ignore'):
        return _Loop(scenario, lanes, kind, int(substeps), settle, tolerance,
                     record).run(progress)


def _can_fork() -> bool:
    try:
        multiprocessing.get_context('fork')
    except ValueError:  # no fork on this platform: run in this process
        return False
    return True


def _run_chunk(args, progress=None):
    scenario, lanes, kind, substeps, settle, tolerance = args
    with np.errstate(all='ignore'):
        return _Loop(scenario, lanes, kind, substeps, settle, tolerance, False).run(progress)


def _worker(send, chunk, parent: int) -> None:
    """Run one chunk in a forked process and send back (True, result) or (False, error)."""
    _worker_init(parent)
    try:
        reply = (True, _run_chunk(chunk))
    except Exception as err:  # noqa: B902 - handed to the parent, which raises it
        reply = (False, err)
    send.send(reply)
    send.close()


def _worker_init(parent: int) -> None:
    """
    Signals in a worker: the parent alone handles them.

    A terminal's Ctrl-C goes to the whole process group: the worker ignores SIGINT
    (no KeyboardInterrupt traceback from it), and dies on the SIGTERM of the parent's
    clean-up or of the kernel when the parent dies (PR_SET_PDEATHSIG).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (AttributeError, OSError):  # not Linux: the parent's clean-up still stops them
        return
    if os.getppid() != parent:  # the parent died before the request: stop now
        os._exit(1)


_PR_SET_PDEATHSIG = 1


def _run_parallel(scenario, lanes, kind, substeps, settle, tolerance, workers, progress):
    """
    Split the lanes into ``workers`` chunks and run them at once.

    The first chunk runs in this process (and reports progress), the others in forked
    processes, each returning its result through a pipe of its own; the results are
    joined in lane order. One process and one pipe per chunk, not a Pool: a worker
    killed by a signal (a terminal's SIGTERM to the group, the OOM killer) cannot leave
    a shared queue locked, and is reported instead of awaited. On any exception here
    (Ctrl-C, SIGTERM turned into an exception by the caller, a dead worker) every
    worker is terminated and reaped before it passes on, with further SIGINT/SIGTERM
    ignored meanwhile.
    """
    bounds = np.linspace(0, len(lanes), min(workers, len(lanes)) + 1).astype(int)
    chunks = [(scenario, lanes.take(slice(a, b)), kind, substeps, settle, tolerance)
              for a, b in zip(bounds[:-1], bounds[1:])]
    ctx = multiprocessing.get_context('fork')
    started = []
    try:
        for chunk in chunks[1:]:
            receive, send = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_worker, args=(send, chunk, os.getpid()), daemon=True)
            started.append((proc, receive))
            proc.start()
            send.close()
        done = {}

        def watch(k, n):  # take the result of a worker that ended: a dead one ends the run
            for i, (proc, receive) in enumerate(started):
                if i not in done and proc.exitcode is not None:
                    done[i] = _receive(proc, receive)
            if progress is not None:
                progress(k, n)

        parts = [_run_chunk(chunks[0], watch)]
        parts += [done[i] if i in done else _receive(proc, receive)
                  for i, (proc, receive) in enumerate(started)]
    except BaseException:
        with _signals_ignored():
            _stop(proc for proc, _ in started)
        raise
    finally:
        for _, receive in started:
            receive.close()
    join = {name: np.concatenate([getattr(p, name) for p in parts]) for name in (
        'max_abs_error', 'max_error_after_settle', 'rms_error_after_settle',
        'convergence_time', 'peak_torque', 'saturated_fraction', 'torque_variation',
        'phi_hat_final', 'finite')}
    return BatchResult(lanes=lanes, controller=kind, substeps=substeps, settle=settle,
                       tolerance=tolerance, steps=parts[0].steps, **join)


class WorkerError(RuntimeError):
    """A worker process of ``simulate_batch`` died before it sent its result."""


def _receive(proc, receive):
    """Return the result a worker sends; raise its error, or WorkerError if it died."""
    try:
        ok, value = receive.recv()
    except EOFError:
        proc.join()
        code = proc.exitcode
        how = (f'killed by {signal.Signals(-code).name}' if code is not None and code < 0
               else f'exit code {code}')
        raise WorkerError(f'worker process {proc.pid} died ({how}) before its result') from None
    proc.join()
    if not ok:
        raise value
    return value


def _stop(procs, timeout: float = 5.0) -> None:
    """SIGTERM every started worker, SIGKILL those still alive after ``timeout``; reap."""
    procs = [p for p in procs if p.pid is not None]
    for proc in procs:
        if proc.exitcode is None:
            proc.terminate()
    for proc in procs:
        proc.join(timeout)
        if proc.exitcode is None:
            proc.kill()
            proc.join()


@contextmanager
def _signals_ignored():
    """Ignore SIGINT and SIGTERM in the block (main thread only), then restore them."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    saved = {sig: signal.signal(sig, signal.SIG_IGN) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)


class _Loop:
    """State and constants of one batched run; ``run`` steps all lanes to the end."""

    def __init__(self, scenario: Scenario, lanes: Lanes, kind: str, substeps: int,
                 settle: float, tolerance: float, record: bool):
        self.scenario, self.lanes, self.kind = scenario, lanes, kind
        self.substeps, self.settle, self.tolerance, self.record = (
            substeps, settle, tolerance, record)
        plant = scenario.plant
        p = plant.arm
        # Plant constants (shared): B11 = a + 2 b c2, B12 = d + b c2, B22 = d, eq. (35).
        self.pa = p.I1 + p.I2 + p.m1 * p.p1 ** 2 + p.m2 * p.p2 ** 2 + p.m2 * p.l1 ** 2
        self.pb = p.m2 * p.l1 * p.p2
        self.pd = p.I2 + p.m2 * p.p2 ** 2
        self.pg1 = (p.m1 * p.p1 + p.m2 * p.l1) * p.g
        self.pg2 = p.m2 * p.p2 * p.g
        self.l1, self.l2 = p.l1, p.l2
        self.tip_const = np.asarray(plant.tip_force, dtype=float)
        # Plant friction per lane, (2, B).
        self.fv = np.asarray(plant.friction.viscous)[:, None] * lanes.viscous_scale[None, :]
        self.fs = np.asarray(plant.friction.coulomb)[:, None] * lanes.coulomb_scale[None, :]
        self.pulse_amp = lanes.pulse_amplitude.T.copy()  # (2, B)
        # Controller model per lane, (B,): the same groups for the scaled parameters.
        m = scenario.controller.model
        s = lanes.mass_scale
        m1, m2, i1, i2 = m.m1 * s, m.m2 * s, m.I1 * s, m.I2 * s
        self.ca = i1 + i2 + m1 * m.p1 ** 2 + m2 * m.p2 ** 2 + m2 * m.l1 ** 2
        self.cb = m2 * m.l1 * m.p2
        self.cd = i2 + m2 * m.p2 ** 2
        gc = 1.0 if scenario.controller.gravity_compensation else 0.0
        self.cg1 = gc * (m1 * m.p1 + m2 * m.l1) * m.g
        self.cg2 = gc * m2 * m.p2 * m.g
        self.k2 = lanes.k2
        limit = getattr(scenario.controller, 'torque_limit', None)
        self.torque_limit = None if limit is None else np.asarray(limit, float)[:, None]
        gains = {kind: {name: np.asarray(value, dtype=float)[:, None]
                        for name, value in vars(getattr(scenario.controller, kind)).items()
                        if isinstance(value, tuple)} for kind in GAINS}
        self.gains = gains[kind]

    def run(self, progress) -> BatchResult:
        """Step every lane through the scenario; metrics (and series) per lane."""
        sc, B = self.scenario, len(self.lanes)
        n = sc.steps + 1
        period_ns = sc.plant.period_ns
        shared = _Shared(sc, 0, min(SHARED_WINDOW, n))
        dt = period_ns * 1e-9
        X = np.empty((4, B))
        X[:2] = np.asarray(sc.plant.initial_position)[:, None]
        X[2:] = np.asarray(sc.plant.initial_velocity)[:, None]
        law = getattr(self, '_law_' + self.kind)
        ctrl_state = {'phi_hat': np.zeros((2, B)), 'rate': np.zeros((2, B)), 'last_t': None}
        absmax = np.zeros((2, B))
        settle_max = np.zeros((2, B))
        settle_sq = np.zeros((2, B))
        settle_n = 0
        peak = np.zeros((2, B))
        sat_count = np.zeros((2, B))
        variation = np.zeros((2, B))
        prev_tau = None
        last_out = np.full((2, B), -1, dtype=np.int64)
        series = ({name: np.empty((n, 2, B)) for name in ('q', 'v', 'tau', 'phi_hat', 'e1')}
                  if self.record else {})
        tol = self.tolerance
        for k in range(n):
            if k == shared.k1:
                shared = _Shared(sc, k, min(k + SHARED_WINDOW, n))
            j = k - shared.k0
            tk = shared.t[j]
            S, C = np.sin(X[:2]), np.cos(X[:2])
            E1, tau, phi_hat = law(j, tk, X, S, C, shared, ctrl_state)  # j: in the window
            if self.torque_limit is not None:
                lim = self.torque_limit
                sat = np.abs(tau) > lim
                sat_count += sat
                if self.kind == 'absmc':  # conditional integration, as Absmc
                    ctrl_state['rate'][:, sat.any(axis=0)] = 0.0
                tau = np.clip(tau, -lim, lim)
            abs_e = np.abs(E1)
            np.maximum(absmax, abs_e, out=absmax)
            if tk >= self.settle:
                np.maximum(settle_max, abs_e, out=settle_max)
                settle_sq += E1 * E1
                settle_n += 1
            np.maximum(peak, np.abs(tau), out=peak)
            if prev_tau is not None:
                variation += np.abs(tau - prev_tau)
            prev_tau = tau
            last_out[abs_e >= tol] = k
            last_out[np.isnan(abs_e)] = k
            if self.record:
                for name, value in (('q', X[:2]), ('v', X[2:]), ('tau', tau),
                                    ('phi_hat', phi_hat), ('e1', E1)):
                    series[name][k] = value
            if k + 1 < n:
                if shared.pulse_on[j]:
                    tau_d = self.pulse_amp + shared.tau_d_others[j][:, None]
                else:
                    tau_d = shared.tau_d_others[j][:, None]
                h_e = self.tip_const + shared.tip[j]
                X = self._rk4(X, S, C, tau, tau_d, h_e, dt)
            if progress is not None and k % 200 == 0:
                progress(k, n)
        conv = np.where(last_out < 0, _t(0, period_ns),
                        np.where(last_out + 1 >= n, np.inf,
                                 _t(np.minimum(last_out + 1, n - 1), period_ns)))
        if settle_n:
            rms = np.sqrt(settle_sq / settle_n)
        else:
            settle_max[:] = np.nan
            rms = np.full((2, B), np.nan)
        out = BatchResult(
            lanes=self.lanes, controller=self.kind, substeps=self.substeps,
            settle=self.settle, tolerance=tol, max_abs_error=absmax.T.copy(),
            max_error_after_settle=settle_max.T.copy(), rms_error_after_settle=rms.T.copy(),
            convergence_time=conv.T.copy(), peak_torque=peak.T.copy(),
            saturated_fraction=(sat_count / n).T.copy(),
            torque_variation=(variation / max(_t(n - 1, period_ns), 1e-12)).T.copy(),
            phi_hat_final=ctrl_state['phi_hat'].T.copy(),
            finite=np.all(np.isfinite(X), axis=0), steps=sc.steps)
        if self.record:
            out.series = {name: value.transpose(0, 2, 1).copy()
                          for name, value in series.items()}
            out.series['t'] = _t(np.arange(n), period_ns)
        return out

    # -- plant ------------------------------------------------------------------------

    def _accel(self, S, C, V, tau, tau_d, h_e):
        """Compute plant ddq (2, B) at sin/cos of q ``S, C`` (2, B), dq ``V`` (2, B), (36)."""
        s1, s2 = S
        c1, c2 = C
        s12 = s1 * c2 + c1 * s2
        c12 = c1 * c2 - s1 * s2
        v1, v2 = V
        # phi = F_v dq + F_s sgn(dq) + J^T h_e + tau_d
        phi = self.fv * V
        phi += self.fs * np.sign(V)
        phi += tau_d
        he1, he2 = h_e
        if he1 or he2:
            jt2 = self.l2 * (c12 * he2 - s12 * he1)
            phi[0] += self.l1 * (c1 * he2 - s1 * he1) + jt2
            phi[1] += jt2
        r = tau - phi
        hs = self.pb * s2
        r[0] += hs * (v2 * (2.0 * v1 + v2))
        r[0] -= self.pg1 * s1 + self.pg2 * s12
        r[1] -= hs * (v1 * v1) + self.pg2 * s12
        bc = self.pb * c2
        b12 = bc + self.pd
        b11 = 2.0 * bc + self.pa
        inv = 1.0 / (b11 * self.pd - b12 * b12)
        a = np.empty_like(r)
        np.multiply(self.pd * r[0] - b12 * r[1], inv, out=a[0])
        np.multiply(b11 * r[1] - b12 * r[0], inv, out=a[1])
        return a

    def _rk4(self, X, S, C, tau, tau_d, h_e, dt):
        """
        Advance by RK4 over one held period in ``substeps`` steps: X (4, B) -> (4, B).

        ``S, C`` are sin/cos of X[:2] (already computed for the controller).
        """
        h = dt / self.substeps
        hh, h6 = 0.5 * h, h / 6.0
        acc = self._accel
        for i in range(self.substeps):
            if i:
                S, C = np.sin(X[:2]), np.cos(X[:2])
            V = X[2:]
            A1 = acc(S, C, V, tau, tau_d, h_e)
            Q2, V2 = X[:2] + hh * V, V + hh * A1
            A2 = acc(np.sin(Q2), np.cos(Q2), V2, tau, tau_d, h_e)
            Q3, V3 = X[:2] + hh * V2, V + hh * A2
            A3 = acc(np.sin(Q3), np.cos(Q3), V3, tau, tau_d, h_e)
            Q4, V4 = X[:2] + h * V3, V + h * A3
            A4 = acc(np.sin(Q4), np.cos(Q4), V4, tau, tau_d, h_e)
            Xn = np.empty_like(X)
            V2 += V3
            V2 *= 2.0
            V2 += V
            V2 += V4
            np.multiply(V2, h6, out=Xn[:2])
            Xn[:2] += X[:2]
            A2 += A3
            A2 *= 2.0
            A2 += A1
            A2 += A4
            np.multiply(A2, h6, out=Xn[2:])
            Xn[2:] += V
            X = Xn
        return X

    # -- controllers (controller model per lane) ---------------------------------------

    def _model_terms(self, S, C, V):
        """Compute the controller model's B entries, C(q, dq) dq, g(q): (B,) or (2, B)."""
        s1, s2 = S
        c1, c2 = C
        v1, v2 = V
        s12 = s1 * c2 + c1 * s2
        bc = self.cb * c2
        b11 = 2.0 * bc + self.ca
        b12 = bc + self.cd
        hs = self.cb * s2
        cor = np.empty((2, V.shape[1]))
        np.multiply(-hs, v2 * (2.0 * v1 + v2), out=cor[0])
        np.multiply(hs, v1 * v1, out=cor[1])
        grav = np.empty_like(cor)
        np.multiply(self.cg2, s12, out=grav[1])
        np.multiply(self.cg1, s1, out=grav[0])
        grav[0] += grav[1]
        return b11, b12, cor, grav

    def _errors(self, k, X, shared):
        E = X[:2] - shared.q_d[k][:, None]
        dE = X[2:] - shared.v_d[k][:, None]
        return E, dE

    def _torque(self, b11, b12, a_cmd, cor, grav):
        tau = np.empty_like(cor)
        np.multiply(b11, a_cmd[0], out=tau[0])
        tau[0] += b12 * a_cmd[1]
        np.multiply(b12, a_cmd[0], out=tau[1])
        tau[1] += self.cd * a_cmd[1]
        tau += cor
        tau += grav
        return tau

    def _law_absmc(self, k, tk, X, S, C, shared, st):
        """Apply ABSMC, eq. (44)-(54), exactly as ``controllers.Absmc``, per lane."""
        g, gv = self.scenario.controller.absmc, self.gains
        dt = 0.0 if st['last_t'] is None else tk - st['last_t']
        st['last_t'] = tk
        lim = g.phi_hat_limit
        phi_hat = np.clip(st['phi_hat'] + dt * st['rate'], -lim, lim)
        st['phi_hat'] = phi_hat
        lam, k1, h = gv['lam'], gv['k1'], gv['h']
        E1, dE1 = self._errors(k, X, shared)
        E2 = dE1 + k1 * E1
        Sv = lam * E1 + E2
        a_cmd = shared.a_d[k][:, None] - (k1 + lam) * dE1 - h * Sv
        b11, b12, cor, grav = self._model_terms(S, C, X[2:])
        tau = self._torque(b11, b12, a_cmd, cor, grav)
        tau += phi_hat
        # dphi_hat/dt = -(1/k2) B^-T s, B symmetric, closed-form 2x2 solve.
        inv = -1.0 / ((b11 * self.cd - b12 * b12) * self.k2)
        rate = np.empty_like(Sv)
        np.multiply(self.cd * Sv[0] - b12 * Sv[1], inv, out=rate[0])
        np.multiply(b11 * Sv[1] - b12 * Sv[0], inv, out=rate[1])
        st['rate'] = rate
        return E1, tau, phi_hat

    def _law_computed_torque(self, k, tk, X, S, C, shared, st):
        """Apply computed torque, as ``controllers.ComputedTorque``."""
        kp, kd = self.gains['kp'], self.gains['kd']
        E, dE = self._errors(k, X, shared)
        a_cmd = shared.a_d[k][:, None] - kd * dE - kp * E
        b11, b12, cor, grav = self._model_terms(S, C, X[2:])
        return E, self._torque(b11, b12, a_cmd, cor, grav), st['phi_hat']

    def _law_smc(self, k, tk, X, S, C, shared, st):
        """Apply boundary-layer SMC, as ``controllers.BoundaryLayerSmc``."""
        g = self.gains
        lam, kk, width = g['lam'], g['k'], g['boundary_layer']
        E, dE = self._errors(k, X, shared)
        s = dE + lam * E
        a_cmd = shared.a_d[k][:, None] - lam * dE - kk * np.clip(s / width, -1.0, 1.0)
        b11, b12, cor, grav = self._model_terms(S, C, X[2:])
        return E, self._torque(b11, b12, a_cmd, cor, grav), st['phi_hat']

    def _law_pd_gravity(self, k, tk, X, S, C, shared, st):
        """Apply PD plus model gravity, as ``controllers.PdGravity``."""
        kp, kd = self.gains['kp'], self.gains['kd']
        E, dE = self._errors(k, X, shared)
        _, _, _, grav = self._model_terms(S, C, X[2:])
        return E, -kp * E - kd * dE + grav, st['phi_hat']
