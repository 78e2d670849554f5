"""
core/controllers.py at its boundaries and in its words.

What the mutation re-run of controllers.py (issue 25) found no test pinned
(docs/MUTATION.md lists the mutants each test kills).
"""

from dataclasses import FrozenInstanceError

import pytest
from twolink_ros.core.controllers import AbsmcGains, LAWS
from twolink_ros.core.errors import ConfigError


@pytest.mark.parametrize('law', sorted(LAWS))
def test_every_laws_gains_are_frozen(law):
    """A gain set after construction would skip its bounds (k2 = 0: a torque of inf)."""
    gains = LAWS[law].gains()
    name = LAWS[law].params[0][0]
    with pytest.raises(FrozenInstanceError):
        setattr(gains, name, getattr(gains, name))


def test_absmc_gains_with_m_only_semi_definite_are_refused_in_one_line():
    """h (k1 + lam) = 1/4 exactly: M of eq. (56) has the eigenvalue 0.0, not > 0."""
    with pytest.raises(ConfigError) as err:
        AbsmcGains(lam=(0.5, 5.0), k1=(0.5, 50.0), h=(0.25, 3.0))
    assert str(err.value) == (
        'absmc gains: M of eq. (56) must be positive definite (lam=(0.5, 5.0), '
        'k1=(0.5, 50.0), h=(0.25, 3.0)); smallest eigenvalue 0')
