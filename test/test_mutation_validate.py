"""
core/validate.py: each validator at its boundary and in its words.

What a mutation run found no test pinned (docs/MUTATION.md lists the mutants each test
kills): the config tests reach these through the dataclasses, mostly by a pattern.
"""

from dataclasses import dataclass

import pytest
from twolink_ros.core.controllers import Law
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.real_arm import ArmPhysics
from twolink_ros.core.validate import (boolean, bounded, Bounds, choice, finite, integer,
                                       per_joint, vector)

POSITIVE = Bounds(minimum=0.0, exclusive=True).check_finite
NON_NEGATIVE = Bounds(minimum=0.0).check_finite


def _refused(call, *args, **kwargs) -> str:
    with pytest.raises(ConfigError) as err:
        call(*args, **kwargs)
    return str(err.value)


@pytest.mark.parametrize('value, message', [
    (True, 'x: expected a number, got True'),
    ('1.0', "x: expected a number, got '1.0'"),
    (None, 'x: expected a number, got None'),
    (float('inf'), 'x: must be finite, got inf'),
    (float('nan'), 'x: must be finite, got nan'),
])
def test_finite_refuses_in_one_line_naming_the_field(value, message):
    assert _refused(finite, 'x', value) == message


def test_finite_and_its_bounds_return_floats_up_to_the_bound():
    assert type(finite('x', 3)) is float and finite('x', -2) == -2.0
    assert POSITIVE('x', 5e-324) == 5e-324 and type(POSITIVE('x', 1)) is float
    assert NON_NEGATIVE('x', 0) == 0.0 and type(NON_NEGATIVE('x', 0)) is float
    assert _refused(POSITIVE, 'x', 0.0) == 'x: must be > 0, got 0.0'
    assert _refused(NON_NEGATIVE, 'x', -5e-324) == 'x: must be >= 0, got -5e-324'
    assert _refused(POSITIVE, 'x', 'a') == "x: expected a number, got 'a'"
    assert _refused(NON_NEGATIVE, 'x', float('inf')) == 'x: must be finite, got inf'


@pytest.mark.parametrize('value, message', [
    (True, 'x: expected an integer, got True'),
    ('3', "x: expected an integer, got '3'"),
    (2.5, 'x: expected an integer, got 2.5'),
    (float('inf'), 'x: expected an integer, got inf'),
])
def test_integer_refuses_in_one_line_naming_the_field(value, message):
    assert _refused(integer, 'x', value) == message


def test_integer_returns_an_int():
    assert integer('x', 3.0) == 3 and type(integer('x', 3.0)) is int
    assert integer('x', -7) == -7


def test_boolean_takes_a_bool_only():
    assert boolean('x', False) is False and boolean('x', True) is True
    assert _refused(boolean, 'x', 1) == 'x: expected true or false, got 1'


@pytest.mark.parametrize('value, size, expected', [
    (1.5, 2, (1.5, 1.5)), (2, 3, (2.0, 2.0, 2.0)), (4, None, (4.0,)),
    ([1, 2, 3], None, (1.0, 2.0, 3.0)), ((0.5, -1), 2, (0.5, -1.0)),
])
def test_vector_broadcasts_a_number_and_gives_floats(value, size, expected):
    result = vector('x', value, size=size)
    assert result == expected and all(type(v) is float for v in result)


@pytest.mark.parametrize('value, size, message', [
    (None, 2, 'x: expected a list of 2 numbers, got None'),
    (None, None, 'x: expected a list of one or more numbers, got None'),
    ([1.0, 2.0, 3.0], 2, 'x: expected 2 values, got 3'),
    ([], None, 'x: expected one or more values, got 0'),
    ([1.0, 'a'], 2, "x[1]: expected a number, got 'a'"),
    ([1.0, -1.0], 2, 'x[1]: must be > 0, got -1.0'),
])
def test_vector_refuses_in_one_line_naming_the_field(value, size, message):
    assert _refused(vector, 'x', value, size=size, check=POSITIVE) == message


def test_vector_checks_finite_by_default():
    assert vector('x', [0.0, -1.0]) == (0.0, -1.0)
    assert _refused(vector, 'x', [0.0, float('nan')]) == 'x[1]: must be finite, got nan'


def test_choice_names_the_options_sorted():
    assert choice('x', 'b', ('b', 'a')) == 'b'
    assert _refused(choice, 'x', 'c', ('b', 'a')) == "x: must be one of ['a', 'b'], got 'c'"


@dataclass
class _Gains:
    a: object = (1.0, 1.0)
    b: object = (2.0, 2.0)
    c: object = 3.0


def _joints(**values) -> tuple:
    gains = _Gains(**values)
    n = per_joint('law', gains, ('a', 'b', 'c'))
    return n, (gains.a, gains.b, gains.c)


def test_per_joint_broadcasts_numbers_to_the_length_most_fields_have():
    assert _joints() == (2, ((1.0, 1.0), (2.0, 2.0), (3.0, 3.0)))
    assert _joints(a=[1, 2, 3], b=(4, 5, 6)) == (3, ((1.0, 2.0, 3.0), (4.0, 5.0, 6.0),
                                                     (3.0, 3.0, 3.0)))
    assert _joints(a=1.0, b=2.0) == (2, ((1.0, 1.0), (2.0, 2.0), (3.0, 3.0)))


def test_per_joint_ties_go_to_the_fields_left_at_their_defaults():
    """Field a typed with three values, b left at its two: the typed a is the odd one."""
    assert _refused(_joints, a=[1.0, 2.0, 3.0]) == 'law.a: expected 2 values like b, got 3'
    assert _refused(_joints, b=[1.0, 2.0, 3.0]) == 'law.b: expected 2 values like a, got 3'


def test_per_joint_without_a_default_takes_the_first_length_of_a_tie():
    assert _refused(_joints, a=[1.0] * 3, b=[1.0] * 4) == 'law.b: expected 3 values like a, got 4'


def test_per_joint_checks_each_value_is_finite_naming_its_index():
    assert _refused(_joints, c=[1.0, float('nan')]) == 'law.c[1]: must be finite, got nan'


def test_per_joint_a_list_typed_for_a_number_default_is_not_at_its_default():
    """Field c (default 3.0) typed with three values ties with a left at two: c is named."""
    gains = _Gains(b=5.0, c=[1.0, 1.0, 1.0])
    assert _refused(per_joint, 'law', gains, ('c', 'a', 'b')) == (
        'law.c: expected 2 values like a, got 3')


def test_per_joint_a_string_or_none_is_one_value_not_a_list():
    assert _refused(_joints, c='abc') == "law.c[0]: expected a number, got 'abc'"
    assert _refused(_joints, c=None) == 'law.c: expected a list of 2 numbers, got None'


def test_bounds_without_a_range_take_any_number_and_say_nothing():
    assert Bounds().text() == '' and Bounds().check('x', -1e300) == -1e300
    assert _refused(Bounds(maximum=1.0).check, 'x', 2.0) == 'x: must be <= 1, got 2.0'
    assert _refused(Bounds(maximum=1.0, why='it hurts').check, 'x', 2.0) == (
        'x: must be <= 1 (beyond it it hurts), got 2.0')


def test_a_bounded_field_without_a_description_has_none():
    """The law registry refuses such a gain: the schema and docs need its description."""
    @dataclass(frozen=True)
    class Bare:
        k: float = bounded(1.0, minimum=0.0)

    with pytest.raises(ValueError) as err:
        Law('bare', 'a law', Bare, output=None, constants=None)
    assert str(err.value) == ("bare: gains ['k'] need a description: declare them with "
                              'gain(default, description)')


def test_a_vector_field_is_named_in_its_errors_by_its_parameter_name():
    assert _refused(ArmPhysics, armature=[1.0, 'a']) == "armature[1]: expected a number, got 'a'"
    assert _refused(ArmPhysics, static_friction='x') == (
        "friction.static[0]: expected a number, got 'x'")
