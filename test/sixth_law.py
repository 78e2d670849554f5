"""
A sixth law, registered in ``LAWS`` by the test process only (a pytest plugin, ``-p``).

``test_a_law_registered_in_a_test_is_picked_up`` starts pytest with it: every list of
laws derives from the registry, so registering one definition before the package's
modules are imported is all a new law takes. Its law is PD plus gravity on gains of its
own class.
"""

from dataclasses import dataclass

from twolink_ros.core.controllers import gain, Law, LAWS
from twolink_ros.core.validate import check_fields, per_joint

NAME = 'pd_sixth'


@dataclass(frozen=True)
class SixthGains:
    """tau = -kp e - kd de + g(q), a law of the tests."""

    kp: tuple = gain((20.0, 20.0), 'proportional gain of the test law [N m/rad]')
    kd: tuple = gain((2.0, 2.0), 'derivative gain of the test law [N m s/rad]')

    def __post_init__(self):
        per_joint(NAME, self, ('kp', 'kd'))
        check_fields(self, f'{NAME}.')


# The law and its constants are pd_gravity's (they read kp and kd only).
PD = LAWS['pd_gravity']
LAWS[NAME] = Law(NAME, 'PD plus model gravity, registered by a test', SixthGains,
                 PD.output, PD.constants)
