#!/usr/bin/env python3
"""
Cost per step of the lockstep stamp join (core.lockstep) next to the code it replaced.

In one process, no DDS: the controller's and the plant's per-step bookkeeping of a
paper-like run (1 kHz, reference and disturbance windows of 100 points, one joint state
or command per step), done by ``StampJoin`` and by the dict code the nodes had before
(commit 83ea7c3: controller_node ``_new_lockstep_state``/``_compute_ready``, plant_node
``_maybe_advance``/``_drop_older_than``; copied here only to be timed). Repeats are
interleaved and the medians compared, because the machine is shared.

Usage::

    .venv/bin/python bench/bench_lockstep.py [--steps 20000] [--repeats 7]
"""

import argparse
from pathlib import Path
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from twolink_ros.core.lockstep import LATEST, ONCE, SAME, StampJoin  # noqa: E402

MS = 1_000_000
WINDOW = 100


def controller_join(steps):
    """Run joint states and reference windows through StampJoin, as controller_node."""
    join = StampJoin({'state': SAME, 'reference': LATEST}, history=64)
    q = (np.zeros(2), np.zeros(2))
    for k in range(steps):
        if k % WINDOW == 0:
            stamps = list(range(k * MS, (k + WINDOW) * MS, MS))
            join.offer_window('reference', stamps, stamps)
        if join.offer('state', k * MS, q) == 'new':
            for stamp in join.ready_stamps():
                join.take(stamp)
                join.done(stamp)


def controller_dicts(steps):
    """Do the same with the controller's dicts of 83ea7c3."""
    states, references, recent, last = {}, {}, {}, None
    q, v = np.zeros(2), np.zeros(2)
    for k in range(steps):
        if k % WINDOW == 0:
            stamps = list(range(k * MS, (k + WINDOW) * MS, MS))
            lim = -1 if last is None else last
            references.update((s, r) for s, r in zip(stamps, stamps) if s > lim)
        stamp = k * MS
        state = (q.tolist(), v.tolist())
        pending = states.get(stamp)
        seen = ((pending[0].tolist(), pending[1].tolist()) if pending is not None
                else recent.get(stamp))
        if not (seen is None and (last is None or stamp > last)):
            if seen == state:
                continue  # a repeat
            raise AssertionError('a second, different joint state')
        states[stamp] = (q, v)
        for s in sorted(s for s in states if s in references):
            a, b = states.pop(s)
            references.pop(s)
            last = s
            recent[s] = (a.tolist(), b.tolist())
            if len(recent) > 64:
                del recent[next(iter(recent))]
        if last is not None:
            for old in [s for s in states if s <= last]:
                del states[old]
            while references and next(iter(references)) <= last:
                del references[next(iter(references))]


def plant_join(steps):
    """Run the command and disturbance windows through StampJoin, as plant_node."""
    join = StampJoin({'command': ONCE, 'disturbance': LATEST, 'tip': LATEST},
                     ('command', 'disturbance'))
    tau = np.zeros(2)
    for k in range(steps):
        stamp = k * MS
        if k % WINDOW == 0:
            stamps = list(range(stamp, stamp + WINDOW * MS, MS))
            join.offer_window('disturbance', stamps, stamps)
        join.missing(stamp, ('disturbance', 'tip'))
        join.offer('command', stamp, tau)
        if join.ready(stamp):
            join.take(stamp)
            join.done(stamp)


def plant_dicts(steps):
    """Do the same with the plant's dicts of 83ea7c3."""
    tau_d, tip, command = {}, {}, None
    tau = np.zeros(2)
    for k in range(steps):
        stamp = k * MS
        if k % WINDOW == 0:
            stamps = list(range(stamp, stamp + WINDOW * MS, MS))
            tau_d.update(zip(stamps, stamps))
        missing = stamp not in tau_d or False and stamp not in tip  # _publish_step
        if command is not None and not missing:
            raise AssertionError('a second command for a step')
        command = tau
        if command is not None and stamp in tau_d:
            tau_d.pop(stamp) if stamp in tau_d else None
            tip.pop(stamp) if stamp in tip else None
            command = None
            nxt = stamp + MS
            for cache in (tau_d, tip):
                if cache and next(iter(cache)) < nxt:
                    for old in [s for s in cache if s < nxt]:
                        del cache[old]


def main():
    """Time each pair, interleaved; print the medians in us per step."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--steps', type=int, default=20000)
    p.add_argument('--repeats', type=int, default=7)
    args = p.parse_args()
    cases = {'controller StampJoin': controller_join, 'controller dicts (83ea7c3)':
             controller_dicts, 'plant StampJoin': plant_join,
             'plant dicts (83ea7c3)': plant_dicts}
    times = {name: [] for name in cases}
    for r in range(args.repeats):
        order = list(cases.items()) if r % 2 == 0 else list(cases.items())[::-1]
        for name, fn in order:
            start = time.perf_counter()
            fn(args.steps)
            times[name].append((time.perf_counter() - start) / args.steps * 1e6)
    for name, t in times.items():
        print(f'{name:28s} {statistics.median(t):6.2f} us/step '
              f'({min(t):.2f}-{max(t):.2f}), median of {args.repeats}')


if __name__ == '__main__':
    main()
