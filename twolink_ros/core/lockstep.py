"""
The lockstep protocol: inputs joined by stamp, one compute per stamp.

In lockstep a node computes the step of a stamp (integer ns) once every input it
requires for that stamp is here: the plant its command (and the disturbance and the tip
wrench when it waits for them), the controller the joint state and the reference point.
Inputs arrive in any order, and ahead of time as windows of several points per message
(``core.windows``). ``StampJoin`` holds them by stamp, says whether a stamp is ready and
what it still misses, hands its values over once (``take``), and forgets everything at
or before the last computed stamp (``done``). It is pure: the nodes call it from their
callbacks, the tests without DDS.

One graph per domain: each input comes once per stamp, so a second one is a verdict
for the caller (``offer``), by the input's policy:

- ``LATEST``: a later value replaces a pending one (a window resent or overlapping).
- ``ONCE``: a second value for a pending stamp is a ``CONFLICT``, whatever it is (the
  plant's command: one per step).
- ``SAME``: a second, equal value is a ``REPEAT`` (nothing new), a different one a
  ``CONFLICT``; the values of the last ``history`` computed stamps are kept to tell
  the two apart after the compute (the controller's joint state).

A value for a stamp already computed is ``LATE`` (dropped) for ``LATEST``, and for the
others a ``REPEAT`` of the kept value or else a ``CONFLICT``. On a conflict
``previous`` holds the value it conflicts with (None: a stamp computed without a kept
value).
"""

from typing import Mapping, Optional, Sequence

LATEST, ONCE, SAME = 'latest', 'once', 'same'
NEW, REPEAT, CONFLICT, LATE = 'new', 'repeat', 'conflict', 'late'

_MISSING = object()


def _sort(pending: dict) -> None:
    """Put ``pending`` in increasing stamp order, in place."""
    items = sorted(pending.items())
    pending.clear()
    pending.update(items)


def _plain(value):
    """Return ``value`` comparable with ``==`` (arrays as lists, tuples element-wise)."""
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value.tolist() if hasattr(value, 'tolist') else value


class StampJoin:
    """Pending inputs by name and stamp; ``required`` names the ones a step waits for."""

    def __init__(self, policies: Mapping[str, str], required: Optional[Sequence[str]] = None,
                 history: int = 64):
        for name, policy in policies.items():
            if policy not in (LATEST, ONCE, SAME):
                raise ValueError(f'{name}: unknown policy {policy!r}')
        self.policies = dict(policies)
        self.required = tuple(policies if required is None else required)
        unknown = set(self.required) - set(self.policies)
        if unknown:
            raise ValueError(f'required inputs without a policy: {sorted(unknown)}')
        self.history = history
        # name -> {stamp: value}, kept in increasing stamp order (pruned from the front).
        self.pending = {name: {} for name in self.policies}
        self._pendings = tuple(self.pending.values())  # the same dicts, for done()
        self._same = tuple(n for n, p in self.policies.items() if p == SAME)
        self._newest = dict.fromkeys(self.policies)  # largest stamp ever pending, by name
        self.last = None        # the last computed stamp
        self.kept = {}          # computed stamp -> {name: value} of the SAME inputs
        self.previous = None    # the value of the last CONFLICT's earlier input
        self._taken = None      # (stamp, values) of the last take

    # --- inputs ------------------------------------------------------------------------
    def offer(self, name: str, stamp: int, value) -> str:
        """Offer one input; return NEW, REPEAT, CONFLICT or LATE (see the module)."""
        pending = self.pending[name]
        policy = self.policies[name]
        last = self.last
        if policy == LATEST:
            if last is not None and stamp <= last:
                return LATE
            self._put(name, pending, stamp, value)
            return NEW
        seen = pending.get(stamp, _MISSING)
        if seen is _MISSING:
            if last is None or stamp > last:
                self._put(name, pending, stamp, value)
                return NEW
            seen = self.kept.get(stamp, {}).get(name, _MISSING)
        if policy == SAME and seen is not _MISSING and _plain(seen) == _plain(value):
            return REPEAT
        self.previous = None if seen is _MISSING else seen
        return CONFLICT

    def offer_window(self, name: str, stamps: Sequence[int], values: Sequence) -> None:
        """Offer the points of a window (stamps increasing) of a LATEST input."""
        if self.policies[name] != LATEST:
            raise ValueError(f'{name}: a window needs the LATEST policy')
        last = self.last
        if last is not None and stamps and stamps[0] <= last:
            pairs = [(s, v) for s, v in zip(stamps, values) if s > last]
            if not pairs:
                return
            stamps, values = [s for s, _ in pairs], [v for _, v in pairs]
        if not len(stamps):
            return
        pending = self.pending[name]
        newest = self._newest[name]
        pending.update(zip(stamps, values))
        if newest is not None and stamps[0] <= newest:
            # Overlaps what is pending: new stamps may lie before pending ones.
            _sort(pending)
        self._newest[name] = stamps[-1] if newest is None else max(newest, stamps[-1])

    def _put(self, name, pending, stamp, value):
        newest = self._newest[name]
        pending[stamp] = value
        if newest is None or stamp > newest:
            self._newest[name] = stamp
        elif len(pending) > 1 and next(reversed(pending)) == stamp:
            # A stamp before pending ones (out of order): keep the stamp order.
            _sort(pending)

    # --- steps -------------------------------------------------------------------------
    def ready(self, stamp: int) -> bool:
        """Return True if every required input of ``stamp`` is here."""
        for name in self.required:
            if stamp not in self.pending[name]:
                return False
        return True

    def missing(self, stamp: int, names: Optional[Sequence[str]] = None) -> list:
        """Return the required inputs (of ``names``, if given) ``stamp`` still waits for."""
        return [n for n in (self.required if names is None else names)
                if n in self.required and stamp not in self.pending[n]]

    def ready_stamps(self) -> list:
        """Return the stamps whose required inputs are all here, oldest first."""
        first, *others = self.required
        pending = self.pending
        return [s for s in pending[first] if all(s in pending[n] for n in others)]

    def take(self, stamp: int) -> dict:
        """Remove and return every input of ``stamp`` (None for an input not here)."""
        values = {name: pending.pop(stamp, None) for name, pending in self.pending.items()}
        self._taken = (stamp, values)
        return values

    def done(self, stamp: int) -> None:
        """Mark ``stamp`` computed: keep its SAME values, forget everything up to it."""
        if self.last is None or stamp > self.last:
            self.last = stamp
        taken = self._taken
        if self._same and taken is not None and taken[0] == stamp:
            kept = {n: taken[1][n] for n in self._same if taken[1][n] is not None}
            if kept:
                self.kept[stamp] = kept
                while len(self.kept) > self.history:
                    del self.kept[next(iter(self.kept))]  # oldest first
        self._taken = None
        last = self.last
        for pending in self._pendings:
            while pending:
                oldest = next(iter(pending))
                if oldest > last:
                    break
                del pending[oldest]
