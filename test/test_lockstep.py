"""The lockstep stamp join (core.lockstep), without DDS: examples and properties."""

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from twolink_ros.core.lockstep import (CONFLICT, LATE, LATEST, NEW, ONCE, REPEAT, SAME,
                                       StampJoin)

MS = 1_000_000


def plant_join(disturbance=True, tip=False):
    """Return the plant's join: the command once per step, the disturbances by stamp."""
    required = ('command',) + ('disturbance',) * disturbance + ('tip',) * tip
    return StampJoin({'command': ONCE, 'disturbance': LATEST, 'tip': LATEST}, required)


def controller_join():
    """Return the controller's join: the joint state (once per stamp), the reference."""
    return StampJoin({'state': SAME, 'reference': LATEST}, ('state', 'reference'))


def test_a_step_waits_for_every_required_input():
    join = plant_join(disturbance=True, tip=True)
    assert join.missing(0) == ['command', 'disturbance', 'tip']
    assert join.offer('command', 0, 'u0') == NEW
    join.offer_window('disturbance', [0, MS], ['d0', 'd1'])
    assert not join.ready(0) and join.missing(0) == ['tip']
    assert join.missing(0, ('disturbance', 'tip')) == ['tip']
    assert join.offer('tip', 0, 'f0') == NEW
    assert join.ready(0)
    assert join.take(0) == {'command': 'u0', 'disturbance': 'd0', 'tip': 'f0'}
    join.done(0)
    assert join.pending == {'command': {}, 'disturbance': {MS: 'd1'}, 'tip': {}}


def test_an_input_not_required_is_taken_when_here():
    join = plant_join(disturbance=False)
    join.offer('command', 0, 'u0')
    assert join.ready(0)
    assert join.take(0) == {'command': 'u0', 'disturbance': None, 'tip': None}
    join.offer_window('disturbance', [MS], ['d1'])
    join.offer('command', MS, 'u1')
    assert join.take(MS)['disturbance'] == 'd1'


def test_a_second_command_for_a_step_is_a_conflict_even_if_equal():
    join = plant_join()
    assert join.offer('command', 0, 1.0) == NEW
    assert join.offer('command', 0, 1.0) == CONFLICT
    assert join.previous == 1.0
    assert join.pending['command'] == {0: 1.0}  # the first one stays


def test_a_repeated_state_is_ignored_a_different_one_is_a_conflict():
    join = controller_join()
    q = (np.array([0.1, 0.2]), np.array([0.0, 0.0]))
    assert join.offer('state', 0, q) == NEW
    assert join.offer('state', 0, (q[0].copy(), q[1].copy())) == REPEAT
    other = (np.array([0.1, 0.3]), np.array([0.0, 0.0]))
    assert join.offer('state', 0, other) == CONFLICT
    assert join.previous is q
    # After the compute the kept value still tells a repeat from a second graph's.
    join.offer_window('reference', [0, MS], ['r0', 'r1'])
    assert join.ready_stamps() == [0]
    join.take(0)
    join.done(0)
    assert join.offer('state', 0, q) == REPEAT
    assert join.offer('state', 0, other) == CONFLICT and join.previous is q


def test_a_state_for_a_computed_stamp_without_a_kept_value_is_a_conflict():
    join = StampJoin({'state': SAME, 'reference': LATEST}, history=2)
    for k in range(4):
        join.offer('state', k * MS, k)
        join.offer('reference', k * MS, k)
        join.take(k * MS)
        join.done(k * MS)
    assert sorted(join.kept) == [2 * MS, 3 * MS]  # the last `history` computed stamps
    assert join.offer('state', 3 * MS, 3) == REPEAT
    assert join.offer('state', MS, 1) == CONFLICT and join.previous is None
    # A stamp skipped (never computed) but older than the last one: too late too.
    assert join.offer('state', 3 * MS - 1, 9) == CONFLICT


def test_done_without_take_keeps_nothing_and_a_failed_compute_is_not_kept():
    join = controller_join()
    join.offer('state', 0, 'x')
    join.offer('reference', 0, 'r')
    join.take(0)        # the compute failed: the caller does not call done(0)
    assert join.last is None and join.kept == {}
    assert join.offer('state', 0, 'x') == NEW  # offered anew, as if first


def test_late_reference_points_are_dropped():
    join = controller_join()
    join.offer('state', 2 * MS, 's2')
    join.offer_window('reference', [0, MS, 2 * MS, 3 * MS], ['r0', 'r1', 'r2', 'r3'])
    assert join.ready_stamps() == [2 * MS]
    join.take(2 * MS)
    join.done(2 * MS)
    assert join.pending['reference'] == {3 * MS: 'r3'}
    assert join.offer('reference', MS, 'again') == LATE
    join.offer_window('reference', [MS, 2 * MS], ['a', 'b'])
    assert join.pending['reference'] == {3 * MS: 'r3'}


def test_overlapping_and_out_of_order_windows_keep_stamp_order():
    join = controller_join()
    join.offer_window('reference', [4, 5, 6], ['a4', 'a5', 'a6'])
    join.offer_window('reference', [1, 2, 5], ['b1', 'b2', 'b5'])   # before and into it
    assert list(join.pending['reference'].items()) == [
        (1, 'b1'), (2, 'b2'), (4, 'a4'), (5, 'b5'), (6, 'a6')]
    join.offer('reference', 3, 'c3')
    assert list(join.pending['reference']) == [1, 2, 3, 4, 5, 6]
    join.done(4)
    assert list(join.pending['reference']) == [5, 6]


def test_bad_specs_are_refused():
    with pytest.raises(ValueError, match='policy'):
        StampJoin({'x': 'sometimes'})
    with pytest.raises(ValueError, match='without a policy'):
        StampJoin({'x': LATEST}, ('y',))
    with pytest.raises(ValueError, match='LATEST'):
        StampJoin({'x': ONCE}).offer_window('x', [0], [1])


# --- properties ----------------------------------------------------------------------
def windows_of(stamps, sizes):
    """Cut ``stamps`` into consecutive windows of the given sizes (cycled)."""
    out, i, j = [], 0, 0
    while i < len(stamps):
        n = sizes[j % len(sizes)]
        out.append(stamps[i:i + n])
        i, j = i + n, j + 1
    return out


def check_pruned(join):
    """Nothing at or before the last computed stamp is pending; stamps increase."""
    for pending in join.pending.values():
        stamps = list(pending)
        assert stamps == sorted(stamps)
        assert join.last is None or all(s > join.last for s in stamps)


@settings(max_examples=200, deadline=None)
@given(steps=st.integers(1, 40), sizes=st.lists(st.integers(1, 7), min_size=1, max_size=4),
       tip=st.booleans(), ahead=st.lists(st.booleans(), min_size=1, max_size=60),
       resend=st.lists(st.booleans(), min_size=1, max_size=10), data=st.data())
def test_plant_steps_get_the_inputs_of_their_stamp(steps, sizes, tip, ahead, resend, data):
    """
    The plant's protocol: step k's command comes after state k; windows come any time.

    Every step is computed once, in order, with the command, disturbance and tip wrench
    of its stamp, whatever the interleaving, windows, resent windows and tip order.
    """
    period = MS
    stamps = [k * period for k in range(steps + 1)]
    join = plant_join(disturbance=True, tip=tip)
    windows = windows_of(stamps, sizes)
    # Resent windows (the same values: a source's retransmission) come in between.
    queue = []
    for i, w in enumerate(windows):
        queue.append(('disturbance', w))
        if resend[i % len(resend)]:
            queue.append(('disturbance', w))
    tips = data.draw(st.permutations(stamps)) if tip else []
    tip_queue = [('tip', [s]) for s in tips]
    events = data.draw(st.permutations(queue + tip_queue)) if tip else queue
    # The disturbance windows keep their order among themselves (one publisher).
    order = iter(e for e in queue)
    events = [next(order) if e[0] == 'disturbance' else e for e in events]
    k, computed, waiting_command = 0, [], True
    flips = iter(ahead * (len(events) + steps + 2))
    while k <= steps - 1:
        stamp = stamps[k]
        if waiting_command and (not events or next(flips)):
            assert join.offer('command', stamp, ('u', stamp)) == NEW
            waiting_command = False
        elif events:
            name, w = events.pop(0)
            if name == 'tip':
                join.offer('tip', w[0], ('f', w[0]))
            else:
                join.offer_window('disturbance', w, [('d', s) for s in w])
        else:
            pytest.fail(f'step {k} is not ready with every input delivered: '
                        f'{join.missing(stamp)}')
        if join.ready(stamp):
            values = join.take(stamp)
            join.done(stamp)
            computed.append((stamp, values))
            k, waiting_command = k + 1, True
            check_pruned(join)
    assert [s for s, _ in computed] == stamps[:steps]
    for stamp, values in computed:
        assert values['command'] == ('u', stamp)
        assert values['disturbance'] == ('d', stamp)
        assert values['tip'] == (('f', stamp) if tip else None)


@settings(max_examples=200, deadline=None)
@given(n=st.integers(1, 40), sizes=st.lists(st.integers(1, 9), min_size=1, max_size=4),
       keep=st.lists(st.booleans(), min_size=1, max_size=16),
       dup=st.lists(st.booleans(), min_size=1, max_size=8), data=st.data())
def test_controller_computes_each_complete_stamp_once_in_order(n, sizes, keep, dup, data):
    """
    The controller's protocol: states in stamp order with gaps, reference windows any time.

    Computed stamps increase, each with its own state and reference point; a stamp with
    both inputs is computed unless a later stamp was computed before it was complete;
    repeated states and resent windows change nothing; nothing old stays pending.
    """
    stamps = [k * MS for k in range(n)]
    states = [s for i, s in enumerate(stamps) if keep[i % len(keep)]]
    state_events = []
    for i, s in enumerate(states):
        state_events.append(('state', s))
        if dup[i % len(dup)]:
            state_events.append(('state', s))  # the same sample again
    ref_events = []
    for i, w in enumerate(windows_of(stamps, sizes)):
        ref_events.append(('reference', w))
        if dup[i % len(dup)]:
            ref_events.append(('reference', w))
    # An interleaving that keeps each stream's own order.
    picks = data.draw(st.permutations([0] * len(state_events) + [1] * len(ref_events)))
    streams = [iter(state_events), iter(ref_events)]
    events = [next(streams[p]) for p in picks]

    join = controller_join()
    computed, complete_at, last_before = [], {}, []
    have = {'state': set(), 'reference': set()}
    for i, (name, what) in enumerate(events):
        last_before.append(join.last)
        if name == 'state':
            value = (np.array([what * 1e-9, 1.0]), np.array([0.0, -what * 1e-9]))
            verdict = join.offer('state', what, value)
            assert verdict in (NEW, REPEAT) or join.last is not None and what <= join.last
            have['state'].add(what)
            new = [what]
        else:
            join.offer_window('reference', what, [('r', s) for s in what])
            have['reference'].update(what)
            new = what
        for s in new:
            if s in have['state'] and s in have['reference'] and s not in complete_at:
                complete_at[s] = i
        for s in join.ready_stamps():
            values = join.take(s)
            computed.append((s, values))
            join.done(s)
        check_pruned(join)
        assert len(join.pending['state']) <= len(states)
    done = [s for s, _ in computed]
    assert done == sorted(set(done))
    for s, values in computed:
        assert values['reference'] == ('r', s)
        assert values['state'][0].tolist() == [s * 1e-9, 1.0]
    for s, i in complete_at.items():
        # Skipped only if a later stamp was computed before this one was complete.
        assert s in done or last_before[i] is not None and last_before[i] >= s
    if all(p == 1 for p in picks[:len(ref_events)]):
        assert done == states  # the reference ahead of every state: nothing skipped
    # A second graph's state for a computed stamp is caught.
    if computed:
        s = computed[-1][0]
        other = (np.array([5.0, 5.0]), np.array([0.0, 0.0]))
        assert join.offer('state', s, other) == CONFLICT
        assert join.previous[0].tolist() == [s * 1e-9, 1.0]
