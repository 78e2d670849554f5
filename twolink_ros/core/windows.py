"""
Samples that arrive ahead of time, several to a message (reference, disturbance).

A source publishes a window of consecutive samples, each valid from its stamp on. In
real time a receiver reads the value for an instant from the newest window: the last
sample at or before it (zero-order hold, as one sample per message is held), or the
first sample when the instant lies before the window.
"""

from bisect import bisect_right
from typing import Sequence

NS = 1_000_000_000  # nanoseconds per second: stamps are integer ns everywhere


class SampleWindow:
    """Stamps [ns, increasing] and one row of values per stamp."""

    def __init__(self, stamps: Sequence[int], rows: Sequence):
        if len(stamps) != len(rows) or not len(stamps):
            raise ValueError('a window needs one row per stamp, at least one')
        self.stamps = list(stamps)
        self.rows = rows

    def at(self, stamp: int):
        """Return the row valid at ``stamp``."""
        return self.rows[max(bisect_right(self.stamps, stamp) - 1, 0)]

    @property
    def span_ns(self) -> int:
        """Time from the first sample to the last [ns]."""
        return self.stamps[-1] - self.stamps[0]
