"""
Margins of each law: how much of what a real arm adds it tolerates before tracking fails.

Each point is the scenario with one value changed (a lane of ``twolink sweep``:
``batch.Lanes``), run offline for the scenario's duration; it is ok when every joint's
max |e1| after ``settle`` is at most ``threshold`` and the state stayed finite
(``BatchResult.tracking_ok``, the sweep's "ok"). Per law and axis the values go from
the configured one outwards along a grid (``AXES``) and stop at the first point that
fails: the margin is the last value before it, "at least" the grid's end when none
failed, and none when the configured scenario itself fails.

Axes: command latency [control periods], payload mass [kg] (a plant of the MuJoCo
engine: the RK4 plant is the controller's own model), position noise [rad]; and for
ABSMC its k2 per joint, the configured k2_j times ``K2_FACTORS`` down and up with the
other joints held at theirs; a k2 point also fails when a joint's torque chatters
(``K2_CHATTER``): below its stability boundary the adaptive loop rings within phi_hat's
limit, with an error the other gains keep small.

The runs go in rounds: the configured scenario of each law, then the next value of
every search still going, all the lanes of a round tasks of one cluster
(``runtime.cluster.run_batches``).
"""

from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from twolink_ros.analysis import tables
from twolink_ros.core.batch import Lanes

# Grid values from the configured one outwards, per axis.
LATENCIES = (1, 2, 4, 8, 16, 32, 64)  # [control periods]
PAYLOADS = (0.5, 1.0, 2.0, 3.0, 5.0, 8.0, 12.0)  # [kg]
NOISES = (1e-5, 3e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2)  # [rad]
K2_FACTORS = (1e-2, 1e-1, 1.0, 10.0, 100.0)
# A k2 point also fails when a joint's torque varies more than this many times as much as
# in the configured run (sum |tau_k+1 - tau_k| / T): the adaptive loop ringing.
K2_CHATTER = 2.0
AXES = {  # name -> (label, unit, lane field, grid)
    'latency': ('latency', 'periods', 'latency', LATENCIES),
    'payload': ('payload', 'kg', 'payload_mass', PAYLOADS),
    'noise': ('position noise', 'rad', 'position_noise', NOISES),
}


@dataclass
class Margin:
    """
    One axis of one law: the values tried outwards from the configured one, and the margin.

    ``up`` and ``down`` are (value, ok) in the order tried (k2: factors on the configured
    gain, so ``configured`` is 1); each ends at its first failure or the grid's end.
    """

    axis: str  # a name of AXES, or 'k2 <joint>'
    configured: float
    configured_ok: bool = False
    up: List[Tuple[float, bool]] = field(default_factory=list)
    down: List[Tuple[float, bool]] = field(default_factory=list)
    grid_up: int = 0  # values the grid has above the configured one (below: grid_down)
    grid_down: int = 0

    @property
    def margin(self) -> Optional[float]:
        """Largest value up to which every point is ok (None: the configured one fails)."""
        return _last_ok(self.configured, self.configured_ok, self.up)

    @property
    def lowest(self) -> Optional[float]:
        """Smallest value down to which every point is ok (None: the configured one fails)."""
        return _last_ok(self.configured, self.configured_ok, self.down)

    @property
    def floor(self) -> bool:
        """Tell whether nothing failed up to the grid's end (the margin is at least it)."""
        return self.configured_ok and _exhausted(self.up, self.grid_up)

    @property
    def floor_down(self) -> bool:
        """Tell whether nothing failed down to the grid's end."""
        return self.configured_ok and _exhausted(self.down, self.grid_down)

    def next_values(self, values_up, values_down) -> list:
        """Return [(direction, value)] still to try after what was tried (one per side)."""
        if not self.configured_ok:
            return []
        out = []
        for side, tried, values in (('up', self.up, values_up),
                                    ('down', self.down, values_down)):
            if (not tried or tried[-1][1]) and len(tried) < len(values):
                out.append((side, values[len(tried)]))
        return out


def _last_ok(configured, configured_ok, tried) -> Optional[float]:
    if not configured_ok:
        return None
    value = configured
    for v, ok in tried:
        if not ok:
            break
        value = v
    return value


def _exhausted(tried, grid) -> bool:
    return len(tried) == grid and all(ok for _, ok in tried)


def axes_of(scenario) -> List[str]:
    """Return the axes that ``scenario``'s plant can take (payload: the MuJoCo engine)."""
    return [name for name in AXES if name != 'payload' or scenario.plant.engine == 'mujoco']


class _Search:
    """The searches of one law: its axes' grids outwards, and the lane of a value."""

    def __init__(self, scenario, law: str):
        self.scenario, self.law = scenario, law
        base = Lanes.like(scenario, 1)
        self.grids = {}  # axis -> (values up, values down, lane maker)
        for name in axes_of(scenario):
            lane_field, grid = AXES[name][2], AXES[name][3]
            configured = float(getattr(base, lane_field)[0])
            self.grids[name] = ([float(v) for v in grid if v > configured], [],
                                lambda v, f=lane_field: {f: [v]}, configured)
        if law == 'absmc':  # the one law with an adaptation gain
            k2 = np.asarray(scenario.controller.law_gains['absmc'].k2, dtype=float)
            for j, joint in enumerate(scenario.joints):
                def gains(factor, j=j):
                    out = k2.copy()
                    out[j] *= factor
                    return {'gains': {'absmc.k2': out[None, :]}}
                self.grids[f'k2 {joint}'] = ([f for f in K2_FACTORS if f > 1.0],
                                             [f for f in reversed(K2_FACTORS) if f < 1.0],
                                             gains, 1.0)
        self.margins = {name: Margin(name, configured, grid_up=len(up), grid_down=len(down))
                        for name, (up, down, _, configured) in self.grids.items()}

    def lanes(self, name: str, value: float) -> Lanes:
        return Lanes.like(self.scenario, 1, **self.grids[name][2](value))

    def pending(self) -> list:
        """Return [(axis, side, value)] of the next round."""
        return [(name, side, value) for name, m in self.margins.items()
                for side, value in m.next_values(*self.grids[name][:2])]


def run_count(scenario, laws: Sequence[str]) -> int:
    """Return the most runs ``margins`` makes (every grid to its end)."""
    return sum(1 + sum(len(up) + len(down) for up, down, *_ in _Search(scenario, law)
                       .grids.values()) for law in laws)


def margins(scenario, laws: Sequence[str], threshold: float, settle: float,
            workers: int = 1, scheduler: Optional[str] = None,
            progress: Optional[Callable[[int, int], None]] = None) -> 'Margins':
    """
    Return the ``Margins`` of ``scenario`` for ``laws``.

    ``threshold`` [rad] and ``settle`` [s] make a point ok; the runs go to a local Dask
    cluster of ``workers`` processes, or ``scheduler`` (``runtime.cluster``).
    ``progress(round, rounds)`` after each round (rounds: the longest grid + 1).
    """
    from contextlib import nullcontext
    from twolink_ros.runtime.cluster import cluster, Job, run_batches, scheduler_address
    searches = [_Search(scenario, law) for law in laws]
    rounds = 1 + max((max(len(up), len(down)) for s in searches
                      for up, down, *_ in s.grids.values()), default=0)
    remote = workers > 1 or scheduler_address(scheduler) is not None
    with cluster(scheduler, workers) if remote else nullcontext() as client:
        def run(jobs):
            return run_batches(jobs, chunk=1, client=client)
        first = run([Job(scenario, Lanes.like(scenario, 1), law, settle=settle)
                     for law in laws])
        calm = {}  # law -> the configured run's torque variation per joint [N m/s]
        for search, result in zip(searches, first):
            calm[search.law] = result.torque_variation[0]
            for margin in search.margins.values():
                margin.configured_ok = bool(result.tracking_ok(threshold)[0])

        def ok(law, name, result) -> bool:
            tracks = bool(result.tracking_ok(threshold)[0])
            if name in AXES:
                return tracks
            # below its boundary the adaptive loop rings while the projection and the
            # other gains keep the error small: the torque's chattering shows it
            return tracks and bool(np.all(result.torque_variation[0]
                                          <= K2_CHATTER * calm[law]))
        for done in range(1, rounds + 1):
            if progress is not None:
                progress(done, rounds)
            todo = [(search, *item) for search in searches for item in search.pending()]
            if not todo:
                break
            results = run([Job(scenario, search.lanes(name, value), search.law,
                               settle=settle) for search, name, _, value in todo])
            for (search, name, side, value), result in zip(todo, results):
                getattr(search.margins[name], side).append(
                    (value, ok(search.law, name, result)))
    return Margins({search.law: search.margins for search in searches}, threshold,
                   settle)


def describe(margin: Margin, unit: str = '') -> str:
    """One cell of the margins table: the margin, '>= X' when nothing failed, or 'fails'."""
    if margin.margin is None:
        return 'fails as configured'
    return f'{">= " if margin.floor else ""}{margin.margin:g}{" " + unit if unit else ""}'


def describe_k2(margin: Margin) -> str:
    """Return the factors on one joint's configured k2 that stay ok: 'x0.01 .. x100'."""
    if margin.margin is None:
        return 'fails as configured'
    low = ('<= ' if margin.floor_down else '') + f'x{margin.lowest:g}'
    high = ('>= ' if margin.floor else '') + f'x{margin.margin:g}'
    return f'{low} .. {high}'


TITLE = '### Margins'  # a subsection of the unknown plant's section


@dataclass
class Margins:
    """The margins of every law, and what made a point ok."""

    found: Dict[str, Dict[str, Margin]]  # law -> axis -> Margin
    threshold: float  # [rad]
    settle: float  # [s]

    def lines(self) -> List[str]:
        """Return the Markdown lines: one row per law, one column per axis."""
        axes = list(dict.fromkeys(name for per_law in self.found.values() for name in per_law))
        plain = [name for name in axes if name in AXES]
        gains = [name for name in axes if name not in AXES]
        header = ['controller'] + [f'{AXES[n][0]} [{AXES[n][1]}]' for n in plain] + gains
        rows = [[law] + [describe(per_law[n]) for n in plain]
                + [describe_k2(per_law[n]) if n in per_law else '-' for n in gains]
                for law, per_law in self.found.items()]
        first = next(iter(self.found.values()))
        values = ', '.join(f'{AXES[n][0]} {first[n].configured:g} {AXES[n][1]}'
                           for n in plain)
        return [TITLE, '',
                'How far each axis can go, alone, from the configured scenario '
                f"({values}) before tracking fails: every joint's max |e1| after t >= "
                f'{self.settle:g} s within {self.threshold:.3g} rad and the state finite, '
                'each point a run of the whole scenario offline (`twolink sweep` over the '
                'same axis gives the full curve). ">=": nothing failed up to the grid\'s '
                'end. k2 (ABSMC): the factors on the configured k2 of one joint, the '
                "others held, that still track with no joint's torque varying more than "
                f'{K2_CHATTER:g} x as much as configured (sum |tau_k+1 - tau_k| / T; below '
                'its boundary the adaptive loop rings).', '',
                tables.markdown_table(header, rows), '']

    def as_json(self) -> dict:
        """Return the margins as comparison.json keeps them (every point tried)."""
        return {'threshold': self.threshold, 'settle': self.settle, 'laws': {
            law: {name: {'configured': m.configured, 'configured_ok': m.configured_ok,
                         'up': m.up, 'down': m.down, 'margin': m.margin,
                         'lowest': m.lowest, 'at_least': m.floor}
                  for name, m in per_law.items()} for law, per_law in self.found.items()}}
