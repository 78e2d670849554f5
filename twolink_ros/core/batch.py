"""
Vectorized closed loop over a batch of scenario variants, for robustness sweeps.

Every lane is the base ``Scenario`` with its own

- controller-model mass scale (mass error: the controller's masses and inertias times
  the scale, on top of the config's own ``model.mass_scale``),
- joint-torque pulse amplitude [N m] per joint (start and width from the config),
- viscous and Coulomb friction scales of the plant (times the config's F_v, F_s),
- gains of any law of ``controllers.LAWS`` (``gains``: 'law.gain' -> values), per joint,
- what a real arm adds (``real_arm``): command latency [control periods], a payload
  mass [kg] and the encoder's position noise [rad]; lanes with any of them run lane by
  lane (the stages are per-lane objects).

The sampled-data loop is ``simulation.sampled_loop``, the one ``simulate`` runs: at
t_k = k * period the reference and disturbance are sampled (``_LaneInputs``), the law
computes tau_k from the state at t_k (``controllers.SampledLaw``: ``control_step``, the
law of ``LAWS``, saturation, the law state's Euler step and projection), and the plant
integrates to t_{k+1} holding tau_k and the disturbance (``_PaperLanes``: ``integrate.rk4``
of ``plant.arm_dynamics``; ``_UrdfLanes`` for an arm of a URDF). Only the elementwise
primitives differ (``model.ArrayOps`` instead of ``FloatOps``): every state component
is a lane array (B,), so one Python step serves B scenarios (an arm of a URDF: the
joints stacked too, (joints, B) arrays, and its model over the lanes, ``_ArmTerms``).

Only running metrics are kept unless ``record=True`` (memory n x B x joints per series).
The lanes of an arm of a URDF advance together too (``_ArmLoop``: Pinocchio's
algorithms over the lanes, the same law); a paper-arm plant under a URDF controller
model (or the reverse) runs its lanes one after another (``_LaneLoop``: the objects of
``simulate``), with the same metrics. Process plumbing (workers, clusters) is not here:
``twolink_ros.runtime`` runs chunks of lanes (``run_chunk``) on Dask.
The reference is shared by all lanes; so are the non-pulse parts of the disturbance.
"""

from dataclasses import dataclass, field, fields, replace
import itertools
from typing import Callable, Dict, Optional, Tuple

import numpy as np

from twolink_ros.core.config import Scenario
from twolink_ros.core.controllers import LAWS, make_controller, SampledLaw, with_lane_gains
from twolink_ros.core.errors import ConfigError, InputError
from twolink_ros.core.integrate import rk4
from twolink_ros.core.model import (ArrayOps, Friction, inertia_groups, LaneOps,
                                    rigid_body_rows)
from twolink_ros.core.plant import (arm_dynamics, ArmConstants, joint_lumped_disturbance,
                                    make_plant, tip_force_of)
from twolink_ros.core.references import ReferenceSample
from twolink_ros.core.simulation import closed_loop, sampled_loop

LANE_FIELDS = ('mass_scale', 'pulse_amplitude', 'viscous_scale', 'coulomb_scale', 'gains',
               'latency', 'payload_mass', 'position_noise')
REAL_ARM_FIELDS = ('latency', 'payload_mass', 'position_noise')  # run lane by lane
PER_JOINT = {'pulse_amplitude'}  # lane fields of shape (B, joints)


def lane_gain(key: str) -> Tuple[str, str, bool]:
    """
    Return (law, gain, one value per joint) of the lane gain ``key``, 'law.gain'.

    Any field of the gains dataclass of a law of ``LAWS``; ConfigError naming ``key``
    if there is none.
    """
    law, _, name = key.partition('.')
    if law not in LAWS:
        raise ConfigError(f'gains: {key!r} is no gain of a law (law.gain, a law of '
                          f'{sorted(LAWS)})')
    defaults = LAWS[law].gains()
    names = [f.name for f in fields(defaults)]
    if name not in names:
        raise ConfigError(f'gains: {law} has no gain {name!r} (its gains: {", ".join(names)})')
    return law, name, isinstance(getattr(defaults, name), tuple)


def lane_constants(law, gains, lanes: 'Lanes') -> tuple:
    """
    Return ``law``'s constants of ``gains``, each gain the lanes vary as lane arrays.

    A gain of one value per joint is one lane array (B,) per joint, a gain of one value
    a lane array (B,) (``controllers.with_lane_gains``).
    """
    varied = {}
    for key, values in lanes.gains.items():
        of, gain, _ = lane_gain(key)
        if of == law.name:
            varied[gain] = tuple(np.ascontiguousarray(values.T)) if values.ndim == 2 else values
    return law.constants(with_lane_gains(gains, varied) if varied else gains)


def _fit(name: str, value, shape: tuple) -> np.ndarray:
    """Return ``value`` broadcast to ``shape`` (a copy); ConfigError naming ``name`` if not."""
    value = np.asarray(value, dtype=float)
    try:
        return np.broadcast_to(value, shape).copy()
    except ValueError:
        raise ConfigError(f'{name}: cannot fit shape {value.shape} to {shape}') from None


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
    ``pulse_amplitude`` (B, joints) joint pulse amplitude [N m];
    ``viscous_scale``, ``coulomb_scale`` (B,) plant friction factors (>= 0);
    ``gains`` the gains the lanes vary, 'law.gain' (``lane_gain``: any gain of a law of
    ``LAWS``) -> (B, joints) for a gain of one value per joint ((B,) given: one per lane
    for every joint), (B,) for a gain of one value; the gains the lanes leave out are
    the scenario's. Each lane's gains are checked as its law's dataclass checks them
    (``check_gains``: ``like`` and a batch run do);
    ``latency`` (B,) command latency [control periods], whole numbers >= 0;
    ``payload_mass`` (B,) [kg] at the config's payload centre of mass (MuJoCo only);
    ``position_noise`` (B,) [rad] standard deviation of the measured positions (the
    config's sensor seed).
    """

    mass_scale: np.ndarray
    pulse_amplitude: np.ndarray
    viscous_scale: np.ndarray
    coulomb_scale: np.ndarray
    gains: Dict[str, np.ndarray] = field(default_factory=dict)
    latency: Optional[np.ndarray] = None  # None: 0 in every lane (so the three below)
    payload_mass: Optional[np.ndarray] = None
    position_noise: Optional[np.ndarray] = None

    def __post_init__(self):
        size = np.size(self.mass_scale)
        object.__setattr__(self, 'mass_scale',
                           _lane_array('mass_scale', self.mass_scale, size, 0.0, True))
        amp = np.array(self.pulse_amplitude, dtype=float)
        if amp.ndim != 2 or amp.shape[0] != size or not np.all(np.isfinite(amp)):
            raise ConfigError(f'pulse_amplitude: expected ({size}, joints) finite values, '
                              f'got shape {amp.shape}')
        object.__setattr__(self, 'pulse_amplitude', amp)
        for name in REAL_ARM_FIELDS:
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros(size))
        for name in ('viscous_scale', 'coulomb_scale', *REAL_ARM_FIELDS):
            object.__setattr__(self, name,
                               _lane_array(name, getattr(self, name), size, 0.0, False))
        if np.any(self.latency != np.round(self.latency)):
            raise ConfigError('latency: every value must be a whole number of control '
                              f'periods, got {float(self.latency[self.latency % 1 != 0][0])}')
        joints, gains = amp.shape[1], {}
        for key, value in dict(self.gains).items():
            per_joint = lane_gain(key)[2]
            value = np.array(value, dtype=float)
            if per_joint and value.shape == (size,):  # one per lane, every joint's
                value = np.repeat(value[:, None], joints, axis=1)
            if value.shape != ((size, joints) if per_joint else (size,)):
                expected = (f'{size} or ({size}, {joints}) values (lanes, joints)' if per_joint
                            else f'{size} values (one per lane)')
                raise ConfigError(f'{key}: expected {expected}, got shape {value.shape}')
            gains[key] = value
        object.__setattr__(self, 'gains', gains)

    def __len__(self) -> int:
        """Count the lanes (B)."""
        return self.mass_scale.size

    @classmethod
    def like(cls, scenario: Scenario, size: int = 1, **values) -> 'Lanes':
        """
        Make ``size`` lanes equal to ``scenario``, fields overridden by ``values``.

        Each value is a scalar or one value per lane, (B,); ``pulse_amplitude`` is a
        scalar (every joint), (joints,) or (B, joints), broadcast to every lane;
        ``gains`` maps 'law.gain' to a scalar or (B,) (one per lane, every joint's), and
        for a gain of one value per joint also to (1, joints) or (B, joints). Raises
        ConfigError naming the field or gain (``check_gains``) if a lane cannot run.
        """
        unknown = set(values) - set(LANE_FIELDS)
        if unknown:
            raise ConfigError(f'lanes: unknown field {sorted(unknown)[0]!r}')
        plant = scenario.plant
        base = {'mass_scale': 1.0, 'viscous_scale': 1.0, 'coulomb_scale': 1.0,
                'pulse_amplitude': scenario.disturbance.torque.pulse.amplitude,
                'latency': plant.actuator.latency, 'payload_mass': plant.physics.payload_mass,
                'position_noise': plant.sensor.position_noise}
        base.update(values)
        joints = len(scenario.joints)
        out = {name: _fit(name, base[name], (size, joints) if name in PER_JOINT else (size,))
               for name in LANE_FIELDS if name != 'gains'}
        gains = {}
        for key, value in dict(base.get('gains', {})).items():
            value = np.asarray(value, dtype=float)
            if lane_gain(key)[2]:  # one value per joint
                gains[key] = _fit(key, value[:, None] if value.ndim == 1 else value,
                                  (size, joints))
            else:
                gains[key] = _fit(key, value, (size,))
        lanes = cls(**out, gains=gains)
        lanes.check_gains(scenario)
        return lanes

    @classmethod
    def grid(cls, scenario: Scenario, **axes) -> Tuple['Lanes', Tuple[str, ...], tuple]:
        """
        Make lanes on the Cartesian product of 1-D ``axes`` (field -> values).

        The first axis varies slowest.

        An axis is a field of ``LANE_FIELDS`` or a gain 'law.gain' (``lane_gain``);
        ``pulse_amplitude`` and gain values are scalars applied to every joint. Returns the
        lanes, the axis names and the grid shape (lane i is ``np.unravel_index(i, shape)``).
        """
        names = tuple(axes)
        values = [np.atleast_1d(np.asarray(axes[n], dtype=float)) for n in names]
        for name, vals in zip(names, values):
            if vals.ndim != 1 or vals.size == 0:
                raise ConfigError(f'{name}: expected a non-empty list of values')
        shape = tuple(v.size for v in values)
        combos = np.array(list(itertools.product(*values)), dtype=float).reshape(-1, len(names))
        columns = {name: combos[:, i] for i, name in enumerate(names)}
        if 'pulse_amplitude' in columns:  # one value for every joint
            columns['pulse_amplitude'] = columns['pulse_amplitude'][:, None]
        gains = {name: columns.pop(name) for name in names if name not in LANE_FIELDS}
        return cls.like(scenario, size=combos.shape[0], gains=gains, **columns), names, shape

    def scenario(self, base: Scenario, i: int) -> Scenario:
        """Return the ordinary ``Scenario`` that lane ``i`` simulates (for ``simulate``)."""
        fr = base.plant.friction
        friction = Friction(tuple(self.viscous_scale[i] * np.asarray(fr.viscous)),
                            tuple(self.coulomb_scale[i] * np.asarray(fr.coulomb)))
        ctrl = base.controller
        scale = float(self.mass_scale[i])
        urdf = None if ctrl.urdf_arm is None else replace(
            ctrl.urdf_arm, mass_scale=ctrl.urdf_arm.mass_scale * scale)
        controller = replace(ctrl, law_gains={**ctrl.law_gains,
                                              **self._law_gains(ctrl.law_gains, i)},
                             model=ctrl.model.with_mass_scale(scale), urdf_arm=urdf)
        torque = base.disturbance.torque
        torque = replace(torque, pulse=replace(
            torque.pulse, amplitude=tuple(self.pulse_amplitude[i])))
        plant = base.plant
        plant = replace(
            plant, friction=friction,
            actuator=replace(plant.actuator, latency=int(self.latency[i])),
            physics=replace(plant.physics, payload_mass=float(self.payload_mass[i])),
            sensor=replace(plant.sensor, position_noise=float(self.position_noise[i])))
        return replace(base, plant=plant, controller=controller,
                       disturbance=replace(base.disturbance, torque=torque))

    def _law_gains(self, law_gains: dict, i: int) -> dict:
        """
        Return {law: its gains dataclass of ``law_gains`` with lane ``i``'s}, checked.

        Of the laws whose gains the lanes vary; all of a law's at once, so that its
        checks see them together.
        """
        changes = {}
        for key, values in self.gains.items():  # keys checked by __post_init__
            law, _, gain = key.partition('.')
            changes.setdefault(law, {})[gain] = (tuple(values[i].tolist()) if values.ndim == 2
                                                 else float(values[i]))
        return {law: replace(law_gains[law], **gains) for law, gains in changes.items()}

    def check_gains(self, scenario: Scenario) -> None:
        """
        Raise ConfigError naming the gain unless every lane's gains are valid for its law.

        Each distinct set of lane gains is checked as the config's are, by the law's
        gains dataclass with the scenario's other gains (each range, and checks of
        several gains together, such as ABSMC's eq. (56)).
        """
        if not self.gains:
            return
        columns = np.column_stack([values.reshape(len(self), -1)
                                   for values in self.gains.values()])
        for i in np.unique(columns, axis=0, return_index=True)[1]:
            self._law_gains(scenario.controller.law_gains, int(i))

    @property
    def real_arm(self) -> bool:
        """Tell whether any lane has latency, a payload or noise (run lane by lane)."""
        return any(np.any(getattr(self, name)) for name in REAL_ARM_FIELDS)

    def take(self, index) -> 'Lanes':
        """Return a subset of the lanes (slice or index array)."""
        return Lanes(**{name: getattr(self, name)[index] for name in LANE_FIELDS
                        if name != 'gains'},
                     gains={key: values[index] for key, values in self.gains.items()})


@dataclass
class BatchResult:
    """
    Metrics per lane, each (B, joints) unless noted; errors in rad, torque N m.

    ``max_abs_error``: max |e1| over the run; ``max_error_after_settle`` and
    ``rms_error_after_settle``: over t >= ``settle``; ``convergence_time`` [s]: first
    time after which |e1| < ``tolerance`` (inf if never), as ``metrics.convergence_time``;
    ``peak_torque``: max |tau| over the run (after saturation);
    ``saturated_fraction``: share of control periods with the torque at its limit;
    ``torque_variation`` [N m/s]: sum |tau_k+1 - tau_k| over the run per second
    (chattering), as ``metrics.compute_metrics``;
    ``phi_hat_final``: last estimate; ``finite`` (B,): the state stayed finite.
    With ``record``: ``t`` (n,) and ``q``, ``v``, ``tau``, ``phi_hat``, ``e1`` of shape
    (n, B, joints).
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

        True where the state stayed finite and every joint's max |e1| after ``settle``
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
        n, joints = k1 - k0, len(scenario.joints)
        self.t = np.array([_t(k, period_ns) for k in range(k0, k1)], dtype=float)
        refs = [scenario.reference.sample(tk) for tk in self.t]
        self.q_d = np.array([r.q for r in refs], dtype=float).reshape(n, joints)
        self.v_d = np.array([r.v for r in refs], dtype=float).reshape(n, joints)
        self.a_d = np.array([r.a for r in refs], dtype=float).reshape(n, joints)
        torque, tip = scenario.disturbance.torque, scenario.disturbance.tip
        others = [torque.impulse.value(tk) + torque.step.value(tk) + torque.sine.value(tk)
                  + torque.noise.value(tk) for tk in self.t]
        self.tau_d_others = np.array(others, dtype=float).reshape(n, joints)
        pulse = torque.pulse
        self.pulse_on = np.array([pulse.on(tk) for tk in self.t])
        # the total force at the tip: the plant's constant contact force plus the profile's
        tips = np.array([tip.value(tk) for tk in self.t], dtype=float).reshape(n, tip.size)
        contact = np.asarray(scenario.plant.tip_force, dtype=float)
        if scenario.plant.urdf_arm is not None:  # (x, y, z) in the base frame, as UrdfPlant
            tips, contact = _tip_3d(tips), _tip_3d(contact)
        self.h_e = tips + contact


def _tip_3d(force: np.ndarray) -> np.ndarray:
    """Return tip forces (..., 2 or 3) as (..., 3): a planar (x, y) is (x, y, 0)."""
    if force.shape[-1] == 3:
        return force
    return np.concatenate([force, np.zeros(force.shape[:-1] + (1,))], axis=-1)


SHARED_WINDOW = 4096


def _t(k, period_ns: int):
    """Time of step k [s] (int or int array), as ``simulation.stamp_ns`` stamps it."""
    return k * period_ns * 1e-9


def simulate_batch(scenario: Scenario, lanes: Lanes, controller: Optional[str] = None,
                   substeps: Optional[int] = None, settle: float = 3.0,
                   tolerance: float = 0.005, duration: Optional[float] = None,
                   record: bool = False,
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
        Law to run (default: the scenario's), a name of ``controllers.LAWS``.
        The lanes' gains of another law (``Lanes.gains``) do not act.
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
        Keep the full series (memory n x B x joints x 8 bytes per series).
    progress : callable, optional
        ``progress(k, n)`` every 200 steps.

    Everything runs in this process; ``twolink_ros.runtime.cluster.run_batch`` runs the
    same lanes chunk by chunk on Dask workers, with the same numbers.

    Returns
    -------
    BatchResult
        Metrics per lane (and the series with ``record``).

    """
    scenario, kind, substeps = checked_run(scenario, lanes, controller, substeps, duration)
    with np.errstate(all='ignore'):
        return _loop_of(scenario, lanes)(scenario, lanes, kind, substeps, settle,
                                         tolerance, record).run(progress)


def checked_run(scenario: Scenario, lanes: Lanes, controller: Optional[str] = None,
                substeps: Optional[int] = None, duration: Optional[float] = None) -> tuple:
    """
    Return (scenario of ``duration``, law name, substeps) of a batch, checked.

    Raises ConfigError naming the argument (``simulate_batch``'s) that cannot run.
    """
    kind = scenario.controller.kind if controller is None else controller
    if kind not in LAWS:
        raise ConfigError(f'controller: must be one of {sorted(LAWS)}, got {kind!r}')
    if duration is not None:
        scenario = replace(scenario, duration=duration)
    substeps = scenario.plant.substeps if substeps is None else substeps
    if int(substeps) != substeps or substeps < 1:
        raise ConfigError(f'substeps: must be an integer >= 1, got {substeps}')
    joints = len(scenario.joints)
    if lanes.pulse_amplitude.shape[1] != joints:
        raise ConfigError(f'pulse_amplitude: expected {joints} values per lane (one per joint '
                          f'of the arm), got {lanes.pulse_amplitude.shape[1]}')
    pulse = scenario.disturbance.torque.pulse
    if np.any(lanes.pulse_amplitude) and pulse.width < 1.0 / scenario.plant.rate:
        raise ConfigError(f'disturbance.torque.pulse.width: {pulse.width} s is shorter than '
                          'the control period and would not be seen')
    lanes.check_gains(scenario)
    for name in REAL_ARM_FIELDS if lanes.real_arm else ():
        # the plant of the largest value refuses what it cannot simulate (a payload on
        # the RK4 plant), here rather than in a worker
        lanes.scenario(scenario, int(np.argmax(getattr(lanes, name))))
    return scenario, kind, int(substeps)


def run_chunk(scenario: Scenario, lanes: Lanes, kind: str, substeps: int, settle: float,
              tolerance: float, progress=None) -> BatchResult:
    """
    Run one chunk of lanes in this process, without recording (a task of a sweep).

    The arguments are those ``simulate_batch`` has checked; ``twolink_ros.runtime``
    ships this function and its arguments to the workers of a cluster.
    """
    with np.errstate(all='ignore'):
        return _loop_of(scenario, lanes)(scenario, lanes, kind, substeps, settle,
                                         tolerance, False).run(progress)


def lane_by_lane(scenario: Scenario, lanes: Optional[Lanes] = None) -> bool:
    """
    Tell whether ``scenario``'s lanes (``lanes``, if given) run one by one, not batched.

    The lanes advance together when plant and controller model are the same kind of
    arm: both the paper's (closed form) or both of a URDF (Pinocchio over lanes), on the
    RK4 engine without real-arm stages. A paper-arm plant under a URDF controller model
    (or the reverse), the MuJoCo engine and a plant behind sensor or actuator stages
    (``real_arm``), or lanes that add them, run lane by lane: the objects of ``simulate``.
    """
    return ((scenario.plant.urdf_arm is None) != (scenario.controller.urdf_arm is None)
            or scenario.plant.engine != 'rk4' or scenario.plant.staged
            or (lanes is not None and lanes.real_arm))


def of_a_urdf(scenario: Scenario) -> bool:
    """Tell whether ``scenario`` simulates or controls an arm of a URDF (Pinocchio)."""
    return scenario.plant.urdf_arm is not None or scenario.controller.urdf_arm is not None


def _loop_of(scenario: Scenario, lanes: Optional[Lanes] = None):
    if lane_by_lane(scenario, lanes):
        return _LaneLoop
    return _Loop if scenario.plant.urdf_arm is None else _ArmLoop


def chunk_bounds(size: int, chunk: int) -> list:
    """
    Return the (start, stop) lane ranges of chunks of at most ``chunk`` lanes, in order.

    They depend on the lane count and ``chunk`` only, never on the workers, so a sweep's
    numbers are the same on any cluster.
    """
    if int(chunk) != chunk or chunk < 1:
        raise ConfigError(f'chunk: must be an integer >= 1, got {chunk}')
    count = max(1, -(-size // int(chunk)))
    bounds = np.linspace(0, size, count + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]


# Lanes per chunk by default: the paper arm's vectorised step pays per lane above a
# thousand lanes, an arm of a URDF from about a hundred (Pinocchio's work per lane; 64
# lanes cost 10 % more per lane than 128, 256 a few % less: BENCHMARKS).
DEFAULT_CHUNK = {'paper': 2048, 'urdf': 128}


def default_chunk(scenario: Scenario) -> int:
    """Return the lanes per chunk a sweep of ``scenario`` uses unless told."""
    return DEFAULT_CHUNK['urdf' if of_a_urdf(scenario) else 'paper']


def joined(parts, lanes: Lanes) -> BatchResult:
    """Return the ``BatchResult`` of ``lanes`` from the results of its chunks, in order."""
    first = parts[0]
    join = {name: np.concatenate([getattr(p, name) for p in parts]) for name in (
        'max_abs_error', 'max_error_after_settle', 'rms_error_after_settle',
        'convergence_time', 'peak_torque', 'saturated_fraction', 'torque_variation',
        'phi_hat_final', 'finite')}
    out = BatchResult(lanes=lanes, controller=first.controller, substeps=first.substeps,
                      settle=first.settle, tolerance=first.tolerance, steps=first.steps,
                      **join)
    if first.series:
        out.series = {name: np.concatenate([p.series[name] for p in parts], axis=1)
                      for name in SERIES}
        out.series['t'] = first.series['t']
    return out


class _Loop:
    """
    The paper arm's lanes advancing together: their constants; ``run`` steps them all.

    The plant is ``_PaperLanes`` (friction per lane), the controller's model the closed
    form ``rigid_body_rows`` with each lane's mass scale; one ``LaneOps`` serves both, so
    the controller and the plant's first RK4 stage share the sines of a state.
    """

    def __init__(self, scenario: Scenario, lanes: Lanes, kind: str, substeps: int,
                 settle: float, tolerance: float, record: bool):
        self.scenario, self.lanes, self.kind = scenario, lanes, kind
        self.substeps, self.settle, self.tolerance, self.record = (
            substeps, settle, tolerance, record)
        plant = scenario.plant
        p = plant.arm
        # Plant: the parameters of ``arm_dynamics``, friction per lane (B,).
        fv = np.asarray(plant.friction.viscous)[:, None] * lanes.viscous_scale[None, :]
        fs = np.asarray(plant.friction.coulomb)[:, None] * lanes.coulomb_scale[None, :]
        self.ops = LaneOps()  # one per loop: the controller and the plant share its trig
        self.plant_params = ArmConstants(
            inertia_groups(p.m1, p.m2, p.l1, p.p1, p.p2, p.I1, p.I2, p.g), p.l1, p.l2,
            fv[0], fv[1], fs[0], fs[1], self.ops)
        self.pulse_amp = lanes.pulse_amplitude.T.copy()  # (joints, B)
        # Controller model per lane (B,): the scaled masses, as Lanes.scenario scales them.
        ctrl = scenario.controller
        m = ctrl.model
        s = lanes.mass_scale
        self.model_groups = inertia_groups(
            m.m1 * s, m.m2 * s, m.l1, m.p1, m.p2, m.I1 * s, m.I2 * s,
            m.g if ctrl.gravity_compensation else 0.0)
        self.law = LAWS[kind]
        self.gains = lane_constants(self.law, ctrl.law_gains[kind], lanes)
        self.lims = tuple(np.asarray(ctrl.torque_limit, float).tolist())

    def run(self, progress) -> BatchResult:
        """Step every lane through the scenario; metrics (and series) per lane."""
        sc, B = self.scenario, len(self.lanes)
        x0 = (*sc.plant.initial_position, *sc.plant.initial_velocity)
        plant = _PaperLanes(tuple(np.full(B, float(x)) for x in x0), self.plant_params,
                            self.substeps)
        controller = _LaneController(self.law, self.gains, self.lims, len(sc.joints),
                                     self.terms, self.ops)
        return _run_lanes(self, plant, controller, progress)

    def terms(self, q, v) -> tuple:
        """Return (B rows, C dq, g) of each lane's controller model, as the law takes them."""
        s1, _, s2, c2, s12, _ = self.ops.trig(q[0], q[1])
        return rigid_body_rows(self.model_groups, s1, s2, c2, s12, v[0], v[1])


class _PaperLanes:
    """
    The paper arm's lanes as a plant of ``simulation.sampled_loop``: ``arm_dynamics``.

    The state is (q1, q2, dq1, dq2), each a lane array (B,); ``params`` those of
    ``arm_dynamics`` with friction per lane. ``step`` takes the total tip force (the
    contact force included, as ``_Shared.h_e``).
    """

    def __init__(self, x: tuple, params: tuple, substeps: int):
        self.x, self.params, self.substeps = x, params, substeps

    @property
    def q(self) -> tuple:
        """Joint positions [rad], one lane array per joint."""
        return self.x[:2]

    @property
    def v(self) -> tuple:
        """Joint velocities [rad/s], one lane array per joint."""
        return self.x[2:]

    def step(self, t, dt, tau, tau_d, h_e) -> None:
        """Advance every lane by ``dt`` holding the torque, tau_d and h_e (zero-order hold)."""
        self.x = rk4(arm_dynamics, t, self.x, (*tau, *tau_d, tip_force_of(*h_e)), dt,
                     self.substeps, self.params)

    def finite(self) -> np.ndarray:
        """Flag the lanes whose state is finite, (B,)."""
        return np.all(np.isfinite(np.array(self.x)), axis=0)


class _LaneController(SampledLaw):
    """
    A law over lane arrays, as ``Controller`` runs it over floats (``SampledLaw``).

    ``terms(q, v)`` gives each lane's model terms, ``gains`` the law's constants (lane
    arrays where a lane has its own), ``lims`` the torque limit per joint.
    """

    def __init__(self, law, gains, lims, joints: int, terms: Callable, ops):
        super().__init__(law, joints, ops)
        self.gains, self.lims, self.terms = gains, lims, terms

    def update(self, t, q, v, ref) -> tuple:
        """Return the ``ControlStep`` of every lane at ``t`` [s]."""
        return self.advance(t, q, v, ref.q, ref.v, ref.a, self.terms(q, v), self.gains,
                            self.lims)


class _LaneInputs:
    """
    ``inputs(k, t_k)`` of ``simulation.sampled_loop`` for lanes: reference, tau_d, h_e.

    The reference and the non-pulse disturbance are shared by the lanes (``_Shared``
    windows), the pulse is each lane's (``pulse_amp``, (joints, B)); tau_d is (joints, B)
    or (joints, 1) and h_e the total tip force (contact included).
    """

    def __init__(self, scenario: Scenario, pulse_amp: np.ndarray):
        self.scenario, self.pulse_amp = scenario, pulse_amp
        self.n = scenario.steps + 1
        self.shared = _Shared(scenario, 0, min(SHARED_WINDOW, self.n))

    def __call__(self, k, tk) -> tuple:
        """Return (reference, tau_d, h_e) of step ``k``."""
        shared = self.shared
        if k == shared.k1:
            shared = self.shared = _Shared(self.scenario, k, min(k + SHARED_WINDOW, self.n))
        j = k - shared.k0  # index in the window
        td = shared.tau_d_others[j][:, None]
        if shared.pulse_on[j]:
            td = self.pulse_amp + td
        return (ReferenceSample(shared.q_d[j], shared.v_d[j], shared.a_d[j]), td,
                shared.h_e[j])


def _run_lanes(loop, plant, controller, progress) -> BatchResult:
    """
    Step ``loop``'s lanes through its scenario: ``sampled_loop`` of ``plant`` and ``controller``.

    The running metrics (and series) per lane; ``progress(k, n)`` every 200 steps.
    """
    sc = loop.scenario
    n = sc.steps + 1
    metrics = _Metrics(len(sc.joints), len(loop.lanes), n, loop.settle, loop.tolerance,
                       loop.record)
    add = metrics.add
    for k, tk, q, v, _, out, _, _ in sampled_loop(plant, controller,
                                                  _LaneInputs(sc, loop.pulse_amp), sc.steps,
                                                  sc.plant.period_ns):
        add(k, tk, out.e1, out.tau, out.saturated, out.phi_hat, q, v)
        if progress is not None and k % 200 == 0:
            progress(k, n)
    return metrics.result(loop, sc.plant.period_ns, plant.finite())


class _ArmLoop:
    """
    The lanes of an arm of a URDF advancing together: the ``_Loop`` of n joints.

    Every state component is a (joints, B) array. The plant is ``UrdfPlant``'s: ABA of
    the URDF by Pinocchio's ``abaInParallel`` over the lanes, the friction of each lane
    and the tip force through J^T. The controller's model is that of
    ``Controller._terms`` as an operator over the lanes (``_ArmTerms``: RNEA and ABA,
    each lane's mass scale); the law is the one ``SampledLaw`` on lane arrays. Each lane
    equals ``simulate`` of it to round-off (test/test_batch.py).
    """

    def __init__(self, scenario: Scenario, lanes: Lanes, kind: str, substeps: int,
                 settle: float, tolerance: float, record: bool):
        import pinocchio as pin  # Pinocchio only for an arm of a URDF (80 ms to import)
        self.pin = pin
        self.scenario, self.lanes, self.kind = scenario, lanes, kind
        self.substeps, self.settle, self.tolerance, self.record = (
            substeps, settle, tolerance, record)
        plant, ctrl = scenario.plant, scenario.controller
        self.plant_model = plant.urdf_arm.load()
        self.plant_pool = pin.ModelPool(self.plant_model.model, 1)
        self.viscous = np.asarray(plant.friction.viscous)[:, None] * lanes.viscous_scale
        self.coulomb = np.asarray(plant.friction.coulomb)[:, None] * lanes.coulomb_scale
        self.pulse_amp = lanes.pulse_amplitude.T.copy()  # (joints, B)
        model = ctrl.urdf_arm.load()
        make_controller(replace(ctrl, kind=kind), model)  # gains of n joints, or ConfigError
        self.no_gravity_pool = pin.ModelPool(model._no_gravity, 1)
        # B a + C dq + g: the model's gravity only with gravity compensation
        self.torque_pool = (pin.ModelPool(model.model, 1) if ctrl.gravity_compensation
                            else self.no_gravity_pool)
        self.rest = np.zeros((model.n, len(lanes)))
        self.mass_scale = lanes.mass_scale
        self.law = LAWS[kind]
        self.gains = lane_constants(self.law, ctrl.law_gains[kind], lanes)
        self.lims = tuple(np.asarray(ctrl.torque_limit, float).tolist())

    def terms(self, q: np.ndarray, v: np.ndarray) -> tuple:
        """Return the controller's model of the lanes at (q, dq), as the law takes it."""
        # a lane gone non-finite is evaluated at rest: its metrics are NaN from its state
        ok = np.isfinite(q).all(axis=0) & np.isfinite(v).all(axis=0)
        if not ok.all():
            q, v = np.where(ok, q, 0.0), np.where(ok, v, 0.0)
        return _ArmTerms(self, q, v), None, None

    def dynamics(self, t, x, u, params) -> tuple:
        """(dq, ddq) of ``UrdfPlant.dynamics`` over lanes: x = (q, dq), u = (tau, tau_d, h_e)."""
        q, v = x
        tau, tau_d, h_e = u
        tip = None
        if np.any(h_e):  # J^T h_e per lane; no contact force is the common case
            jac = self.plant_model.jacobian
            tip = np.stack([jac(q[:, i]).T @ h_e for i in range(q.shape[1])], axis=1)
        phi = joint_lumped_disturbance(self.viscous, self.coulomb, v, tau_d, tip)
        return v, _over_lanes(self.pin.abaInParallel, self.plant_pool, q, v, tau - phi)

    def run(self, progress) -> BatchResult:
        """Step every lane through the scenario; metrics (and series) per lane."""
        sc, B = self.scenario, len(self.lanes)
        plant = _UrdfLanes(
            np.repeat(np.asarray(sc.plant.initial_position, float)[:, None], B, axis=1),
            np.repeat(np.asarray(sc.plant.initial_velocity, float)[:, None], B, axis=1),
            self.dynamics, self.substeps)
        controller = _ArmController(self.law, self.gains, self.lims, plant.q.shape,
                                    self.terms)
        return _run_lanes(self, plant, controller, progress)


class _StackedOps(ArrayOps):
    """``ArrayOps`` for a law run once on all joints stacked: (joints, B) arrays."""

    @staticmethod
    def any_of(flags):
        """Flag the lanes where any joint is flagged: ``flags`` is [(joints, B)], gives (B,)."""
        return np.any(flags[0], axis=0)


def _stacked(value, joints: int):
    """Return a law's constant per joint as [a (joints, 1) or (joints, B) array]; else as is."""
    if isinstance(value, (tuple, list)) and len(value) == joints:
        value = np.array(value, dtype=float)
        return [value[:, None] if value.ndim == 1 else value]
    return value


class _ArmController(SampledLaw):
    """
    A law over the lanes of an arm of a URDF, its joints stacked: ``_LaneController``'s.

    The law runs as if the arm had one joint whose values are (joints, B) arrays
    (``_StackedOps``: saturation of any joint freezes the lane's rate, as per joint), so
    each of its operations is one numpy call for every joint and lane: the same
    operations on the same numbers as joint by joint, in a seventh of the calls for the
    Panda. The step's per-joint fields are given back as (joints, B) arrays.
    """

    def __init__(self, law, gains, lims, shape: tuple, terms: Callable):
        super().__init__(law, 1, _StackedOps)
        joints = shape[0]
        self.gains = tuple(_stacked(k, joints) for k in gains)
        self.lims = _stacked(lims, joints)
        self.shape, self.terms = shape, terms

    def update(self, t, q, v, ref) -> tuple:
        """Return the ``ControlStep`` of every lane at ``t`` [s], fields (joints, B)."""
        out = self.advance(t, (q,), (v,), (ref.q[:, None],), (ref.v[:, None],),
                           (ref.a[:, None],), self.terms(q, v), self.gains, self.lims)
        shape = self.shape
        return out._replace(**{name: np.broadcast_to(getattr(out, name)[0], shape)
                               for name in ('tau', 'e1', 'e2', 's', 'phi_hat', 'saturated')})


class _ArmTerms:
    """
    The controller's model of the lanes at one state (q, dq), each (joints, B).

    The operator form of ``terms`` (``controllers.matvec``): B x, B^-1 s, B a + C dq + g
    and g by Pinocchio over the lanes (RNEA at rest without gravity, ABA at rest without
    gravity, RNEA, RNEA at rest), each times the lane's mass scale (the terms are linear
    in the masses and inertias, which ``Lanes.scenario`` scales). B is never formed: a
    CRBA per lane in Python, a batched solve and the products by rows cost more than one
    RNEA and one ABA over the lanes (BENCHMARKS.md). The joints are stacked
    (``_ArmController``): each method takes and returns [a (joints, B) array], or a float
    or (joints, 1) array shared by the lanes.
    """

    def __init__(self, loop: '_ArmLoop', q: np.ndarray, v: np.ndarray):
        self.loop, self.q, self.v = loop, q, v

    def _columns(self, x) -> np.ndarray:
        """Return [x] as a (joints, B) array."""
        out = np.empty(self.q.shape)
        out[:] = x[0]
        return out

    def times(self, x) -> list:
        """Return B(q) x per lane."""
        loop = self.loop
        return [_over_lanes(loop.pin.rneaInParallel, loop.no_gravity_pool, self.q, loop.rest,
                            self._columns(x)) * loop.mass_scale]

    def solve(self, s) -> list:
        """Return B(q)^-1 s per lane."""
        loop = self.loop
        return [_over_lanes(loop.pin.abaInParallel, loop.no_gravity_pool, self.q, loop.rest,
                            self._columns(s)) / loop.mass_scale]

    def torque(self, a) -> list:
        """Return B(q) a + C(q, dq) dq + g(q) per lane (g zero without gravity compensation)."""
        loop = self.loop
        return [_over_lanes(loop.pin.rneaInParallel, loop.torque_pool, self.q, self.v,
                            self._columns(a)) * loop.mass_scale]

    def gravity(self) -> list:
        """Return g(q) per lane (zero without gravity compensation)."""
        loop = self.loop
        return [_over_lanes(loop.pin.rneaInParallel, loop.torque_pool, self.q, loop.rest,
                            loop.rest) * loop.mass_scale]


class _UrdfLanes:
    """
    The lanes of an arm of a URDF as a plant of ``simulation.sampled_loop``.

    The state is (q, dq), two (joints, B) arrays advanced by the one RK4 of
    ``dynamics`` (``_ArmLoop.dynamics``); ``step`` takes the total tip force (3,).
    """

    def __init__(self, q: np.ndarray, v: np.ndarray, dynamics: Callable, substeps: int):
        self.q, self.v, self.dynamics, self.substeps = q, v, dynamics, substeps

    def step(self, t, dt, tau, tau_d, h_e) -> None:
        """Advance every lane by ``dt`` holding the torque, tau_d and h_e (zero-order hold)."""
        self.q, self.v = rk4(self.dynamics, t, (self.q, self.v), (np.array(tau), tau_d, h_e),
                             dt, self.substeps)

    def finite(self) -> np.ndarray:
        """Flag the lanes whose state is finite, (B,)."""
        return np.isfinite(self.q).all(axis=0) & np.isfinite(self.v).all(axis=0)


def _over_lanes(algorithm, pool, *columns) -> np.ndarray:
    """
    Return ``algorithm`` (Pinocchio's ``abaInParallel``, ``rneaInParallel``) of lanes.

    Each argument is (joints, B), one lane a column; one thread (the workers of a cluster
    are the parallelism). A single column is given twice: the binding takes an array of
    one column for a row.
    """
    if columns[0].shape[1] == 1:
        return algorithm(1, pool, *(np.repeat(c, 2, axis=1) for c in columns))[:, :1]
    return algorithm(1, pool, *columns)


class _LaneLoop:
    """
    The lanes of an arm of a URDF, one after another, with ``_Loop``'s interface.

    Each lane is the scenario ``Lanes.scenario`` makes, stepped by
    ``simulation.closed_loop`` (the objects ``simulate`` and the nodes run: Pinocchio
    evaluates one state at a time, so lane arrays would gain nothing); its metrics are
    kept as the batched loop keeps them, so memory does not grow with the run.
    """

    def __init__(self, scenario: Scenario, lanes: Lanes, kind: str, substeps: int,
                 settle: float, tolerance: float, record: bool):
        self.scenario, self.lanes, self.kind = scenario, lanes, kind
        self.substeps, self.settle, self.tolerance, self.record = (
            substeps, settle, tolerance, record)

    def run(self, progress) -> BatchResult:
        """Step every lane through the scenario in turn; metrics (and series) per lane."""
        sc, B = self.scenario, len(self.lanes)
        n = sc.steps + 1
        parts = []
        for i in range(B):
            lane = self.lanes.scenario(sc, i)
            plant = make_plant(replace(lane.plant, substeps=self.substeps))
            metrics = _Metrics(len(sc.joints), 1, n, self.settle, self.tolerance, self.record)
            k = -1
            try:
                for k, tk, q, v, _, out, _, _ in closed_loop(
                        lane, replace(lane.controller, kind=self.kind), plant):
                    metrics.add(k, tk, out.e1[:, None], out.tau[:, None],
                                out.saturated[:, None], out.phi_hat[:, None], q[:, None],
                                v[:, None])
                    if progress is not None and k % 200 == 0:
                        progress((i * n + k) // B, n)
            except InputError:  # the state diverged: the rest of the lane is NaN, as batched
                nan = np.full((len(sc.joints), 1), np.nan)
                for k in range(k + 1, n):
                    metrics.add(k, _t(k, sc.plant.period_ns), nan, nan, nan > 0, nan, nan, nan)
            finite = np.array([np.isfinite(plant.q).all() and np.isfinite(plant.v).all()])
            parts.append(metrics.result(self, sc.plant.period_ns, finite))
        return joined(parts, self.lanes)


class _Metrics:
    """
    The running metrics of a ``BatchResult`` over (joints, B) arrays, added step by step.

    The batched loop adds every lane at once, the loop of an arm of a URDF one lane at a
    time (B = 1); with ``record`` the series too.
    """

    def __init__(self, joints: int, lanes: int, n: int, settle: float, tolerance: float,
                 record: bool):
        shape = (joints, lanes)
        self.n, self.settle, self.tolerance = n, settle, tolerance
        self.phi_hat = np.zeros(shape)
        self.absmax = np.zeros(shape)
        self.settle_max = np.zeros(shape)
        self.settle_sq = np.zeros(shape)
        self.settle_n = 0
        self.peak = np.zeros(shape)
        self.sat_count = np.zeros(shape)
        self.variation = np.zeros(shape)
        self.prev_tau = None
        self.last_out = np.full(shape, -1, dtype=np.int64)
        self.series = ({name: np.empty((n, *shape)) for name in SERIES} if record else {})

    def add(self, k, tk, e1, tau, saturated, phi_hat, q, v) -> None:
        """Add step ``k`` at ``tk``: per joint a lane array (or a float) of each quantity."""
        rows = self.phi_hat.shape[0]
        E1 = np.array(e1)
        tau = np.array(tau)
        self.phi_hat[:] = np.reshape(phi_hat, (rows, -1))  # a law without one: a 0 per joint
        self.sat_count += np.reshape(saturated, (rows, -1))
        abs_e = np.abs(E1)
        np.maximum(self.absmax, abs_e, out=self.absmax)
        if tk >= self.settle:
            np.maximum(self.settle_max, abs_e, out=self.settle_max)
            self.settle_sq += E1 * E1
            self.settle_n += 1
        np.maximum(self.peak, np.abs(tau), out=self.peak)
        if self.prev_tau is not None:
            self.variation += np.abs(tau - self.prev_tau)
        self.prev_tau = tau
        self.last_out[abs_e >= self.tolerance] = k
        self.last_out[np.isnan(abs_e)] = k
        if self.series:
            for name, value in zip(SERIES, (q, v, tau, self.phi_hat, E1)):
                self.series[name][k] = value

    def result(self, loop, period_ns: int, finite: np.ndarray) -> 'BatchResult':
        """Return the ``BatchResult`` of ``loop`` (its lanes, law, substeps) so far."""
        n, last_out = self.n, self.last_out
        conv = np.where(last_out < 0, _t(0, period_ns),
                        np.where(last_out + 1 >= n, np.inf,
                                 _t(np.minimum(last_out + 1, n - 1), period_ns)))
        if self.settle_n:
            rms = np.sqrt(self.settle_sq / self.settle_n)
            settle_max = self.settle_max
        else:
            settle_max = rms = np.full(self.absmax.shape, np.nan)
        out = BatchResult(
            lanes=loop.lanes, controller=loop.kind, substeps=loop.substeps,
            settle=self.settle, tolerance=self.tolerance, max_abs_error=self.absmax.T.copy(),
            max_error_after_settle=settle_max.T.copy(), rms_error_after_settle=rms.T.copy(),
            convergence_time=conv.T.copy(), peak_torque=self.peak.T.copy(),
            saturated_fraction=(self.sat_count / n).T.copy(),
            torque_variation=(self.variation / max(_t(n - 1, period_ns), 1e-12)).T.copy(),
            phi_hat_final=self.phi_hat.T.copy(), finite=finite, steps=n - 1)
        if self.series:
            out.series = {name: value.transpose(0, 2, 1).copy()
                          for name, value in self.series.items()}
            out.series['t'] = _t(np.arange(n), period_ns)
        return out


# The series a recording batch keeps, (n, B, joints) each.
SERIES = ('q', 'v', 'tau', 'phi_hat', 'e1')
