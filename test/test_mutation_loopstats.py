"""
core/loopstats.py: its figures before any sample, after the loop closes, and at its bins.

What a mutation run found no test pinned (docs/MUTATION.md lists the mutants each test
kills).
"""

import pytest
from twolink_ros.core.loopstats import LoopStats

US = 1_000


def _answered(latencies_us) -> LoopStats:
    """Return a closed loop whose states are each answered after the given latency [us]."""
    stats = LoopStats(closed=True)
    t = 0
    for latency in latencies_us:
        stats.state_sent(t)
        stats.command_in(t + int(latency * US))
        t += int(latency * US) + US
    return stats


def test_figures_of_a_loop_without_a_tick_are_zero_and_named_for_diagnostics():
    stats = LoopStats(closed=True)
    assert stats.deadline() is False  # no joint state sent yet: no tick
    values = stats.values()
    nan = {k for k, v in values.items() if v != v}
    assert nan == {'latency_p50_us', 'latency_p99_us', 'latency_p99.9_us'}
    assert {k: v for k, v in values.items() if k not in nan} == {
        'ticks': 0, 'deadline_misses': 0, 'deadline_miss_percent': 0.0,
        'longest_miss_run': 0, 'current_miss_run': 0, 'latency_samples': 0,
        'latency_max_us': 0.0}


def test_the_command_that_closes_the_loop_starts_the_latencies():
    stats = LoopStats()
    stats.state_sent(0)
    stats.command_in(5_000 * US)  # closes the loop: not a sample
    stats.state_sent(10_000 * US)
    stats.command_in(10_200 * US)
    assert (stats.samples, stats.max_ns) == (1, 200 * US)


def test_the_miss_percent_and_the_current_run():
    stats = LoopStats(closed=True)
    for t, answered in enumerate([True, False, True, False]):
        stats.state_sent(t * 1000 * US)
        if answered:
            stats.command_in(t * 1000 * US + 100 * US)
        stats.deadline()
    values = stats.values()
    assert values['deadline_miss_percent'] == 50.0 and values['current_miss_run'] == 1
    assert values['ticks'] == 4 and values['longest_miss_run'] == 1


def test_percentiles_are_the_upper_edges_of_10_us_bins():
    """1000 samples of 95 us and one of 300 us: p50, p99 and p99.9 are the 100 us edge."""
    values = _answered([95.0] * 1000 + [300.0]).values()
    assert (values['latency_p50_us'], values['latency_p99_us'], values['latency_p99.9_us'],
            values['latency_max_us']) == (100.0, 100.0, 100.0, 300.0)
    assert _answered([15.0, 100.0]).percentile_us(0.5) == 20.0
    stats = _answered([15.0, 95.0, 95.0, 42.0])
    assert stats.percentile_us(0.5) == 50.0
    assert stats.percentile_us(0.99) == 95.0  # its bin's edge is beyond the maximum


def test_a_sample_beyond_50_ms_gives_the_maximum_as_its_percentile():
    stats = _answered([50_005.0, 60_000.0])
    assert stats.percentile_us(0.5) == pytest.approx(60_000.0)
    assert _answered([49_995.0, 60_000.0]).percentile_us(0.5) == 50_000.0


def test_summary_is_one_line_of_every_figure():
    """The line bench/bench_realtime.py reads back from the plant's log."""
    stats = _answered([95.0] * 3 + [300.0])
    stats.deadline()
    stats.state_sent(10 ** 10)
    stats.deadline()
    assert stats.summary() == ('2 ticks, latency p50 100 us, p99 300 us, p99.9 300 us, '
                               'max 300 us; deadline misses 1 (50.000 %), longest run 1')
