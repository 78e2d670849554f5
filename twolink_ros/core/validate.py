"""
Small validators shared by the config dataclasses; each names the bad field.

A field that is a parameter is declared with ``bounded`` (default, description, range or
choices): the one place of its bounds. Its dataclass checks them with ``check_fields``
and the parameter schema (``core.params``) takes them from the field (``bounds_of``),
so the node's declared range, the docs and every check agree.
"""

from collections import Counter
from dataclasses import dataclass, field, fields, MISSING
import functools
import math
from typing import Optional

import numpy as np

from twolink_ros.core.errors import ConfigError


def finite(name: str, value: float) -> float:
    """Return ``value`` as float, or raise ConfigError naming ``name``."""
    if isinstance(value, (bool, str)):
        raise ConfigError(f'{name}: expected a number, got {value!r}')
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f'{name}: expected a number, got {value!r}') from None
    if not math.isfinite(value):
        raise ConfigError(f'{name}: must be finite, got {value}')
    return value


def integer(name: str, value) -> int:
    """Return ``value`` as int if it is a whole finite number (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f'{name}: expected an integer, got {value!r}')
    if not math.isfinite(value) or int(value) != value:
        raise ConfigError(f'{name}: expected an integer, got {value!r}')
    return int(value)


def boolean(name: str, value) -> bool:
    """Return ``value`` if it is a bool (YAML true/false), else raise naming ``name``."""
    if not isinstance(value, bool):
        raise ConfigError(f'{name}: expected true or false, got {value!r}')
    return value


def vector(name: str, value, size: Optional[int] = 2, check=finite) -> tuple:
    """Return ``value`` as ``size`` floats (None: one or more), each passing ``check``."""
    if np.isscalar(value):
        value = [value] * (size or 1)
    try:
        items = list(value)
    except TypeError:
        raise ConfigError(f'{name}: expected a list of {size or "one or more"} numbers, got '
                          f'{value!r}') from None
    if len(items) != size if size is not None else not items:
        raise ConfigError(f'{name}: expected {size or "one or more"} values, got {len(items)}')
    return tuple(check(f'{name}[{i}]', v) for i, v in enumerate(items))


def choice(name: str, value: str, options) -> str:
    """Return ``value`` if it is one of ``options``."""
    if value not in options:
        raise ConfigError(f'{name}: must be one of {sorted(options)}, got {value!r}')
    return value


@dataclass(frozen=True)
class Bounds:
    """
    The allowed values of a parameter (of each element of a list).

    ``minimum`` is inclusive unless ``exclusive`` (a value that must be > 0), ``maximum``
    inclusive; ``choices`` the allowed strings; ``why`` says what goes wrong beyond the
    maximum (a safety that would no longer protect), said when a value exceeds it.
    """

    minimum: Optional[float] = None
    maximum: Optional[float] = None
    exclusive: bool = False
    choices: Optional[tuple] = None
    why: str = ''

    def text(self) -> str:
        """Describe the range, e.g. ``> 0`` or ``>= 1, <= 1000`` ('' without one)."""
        parts = []
        if self.minimum is not None:
            parts.append(f'{">" if self.exclusive else ">="} {self.minimum:g}')
        if self.maximum is not None:
            parts.append(f'<= {self.maximum:g}')
        return ', '.join(parts)

    def check(self, name: str, value):
        """Return ``value`` (a number, or a string with choices) if allowed, else ConfigError."""
        if self.choices is not None:
            return choice(name, value, self.choices)
        low, high = self.minimum, self.maximum
        below = low is not None and (value <= low if self.exclusive else value < low)
        if below or (high is not None and value > high):
            why = f' (beyond it {self.why})' if self.why and not below else ''
            raise ConfigError(f'{name}: must be {self.text()}{why}, got {value}')
        return value

    def check_finite(self, name: str, value) -> float:
        """Return ``value`` as a finite float within the range (a ``vector`` check)."""
        return self.check(name, finite(name, value))


def bounded(default=MISSING, description: str = '', *, minimum=None, maximum=None,
            exclusive: bool = False, choices=None, why: str = '', name: str = ''):
    """
    Return a dataclass field that is a parameter: its default, description and bounds.

    ``name``: what errors call it when that is not the field's name (``friction.static``
    for ``static_friction``). The dataclass checks it with ``check_fields``.
    """
    metadata = {'bounds': Bounds(minimum, maximum, exclusive, choices, why)}
    if description:
        metadata['description'] = description
    if name:
        metadata['name'] = name
    return field(default=default, metadata=metadata)


@functools.lru_cache(maxsize=None)
def _fields_of(cls) -> dict:
    return {f.name: f for f in fields(cls)}


def field_of(owner, attr: str):
    """Return the ``dataclasses.Field`` ``attr`` of dataclass ``owner`` (a class or instance)."""
    return _fields_of(owner if isinstance(owner, type) else type(owner))[attr]


def bounds_of(owner, attr: str) -> Bounds:
    """Return the bounds of field ``attr`` of dataclass ``owner`` (none: ``Bounds()``)."""
    return field_of(owner, attr).metadata.get('bounds', Bounds())


def field_name(owner, attr: str, prefix: str = '') -> str:
    """Return what errors call field ``attr``: ``prefix`` + its ``bounded`` name or its own."""
    return prefix + field_of(owner, attr).metadata.get('name', attr)


@functools.lru_cache(maxsize=None)
def _bounded_fields(cls) -> tuple:
    """(attr, name, bounds, its kind: 'choice', 'int', 'float' or 'sequence') of each."""
    out = []
    for f in fields(cls):
        bounds = f.metadata.get('bounds')
        if bounds is None:
            continue
        kind = ('choice' if bounds.choices is not None else
                'int' if isinstance(f.default, int) and not isinstance(f.default, bool) else
                'float' if isinstance(f.default, float) else 'sequence')
        out.append((f.name, f.metadata.get('name', f.name), bounds, kind))
    return tuple(out)


def check_fields(config, prefix: str = '') -> None:
    """
    Check every ``bounded`` field of dataclass ``config`` against its bounds.

    A field with a number default is stored as a finite float (an int if the default
    is one); any other is a sequence the dataclass has sized first (e.g. by ``vector``),
    checked element by element (``name[i]``); a string with choices against them. Raises
    ConfigError naming ``prefix`` + the field (e.g. ``pulse.width: must be > 0, got 0.0``).
    """
    for attr, name, bounds, kind in _bounded_fields(type(config)):
        name = prefix + name
        value = getattr(config, attr)
        if kind == 'choice':
            bounds.check(name, value)
        elif kind == 'sequence':
            for i, item in enumerate(value):
                bounds.check_finite(f'{name}[{i}]', item)
        else:
            value = integer(name, value) if kind == 'int' else finite(name, value)
            object.__setattr__(config, attr, bounds.check(name, value))


def _equal(value, default) -> bool:
    try:
        return tuple(value) == tuple(default)
    except TypeError:
        return False


def per_joint(section: str, config, names) -> int:
    """
    Validate the per-joint vectors ``names`` of dataclass ``config``: one length n; return n.

    n is the length most of them have (ties go to the fields left at their defaults: a
    default is what the user did not type; 2, the paper arm's, if every one is a
    number); a number is broadcast to n; any vector of another length is named. Each
    field is replaced by its tuple of finite floats (its bounds: ``check_fields``).
    """
    values = {name: getattr(config, name) for name in names}
    defaults = {f.name: f.default for f in fields(config)}
    lengths = {name: len(v) for name, v in values.items()
               if not np.isscalar(v) and hasattr(v, '__len__')}
    n = 2
    if lengths:
        count = Counter(lengths.values())
        best = max(count.values())
        tied = [size for size, c in count.items() if c == best]
        at_default = [lengths[name] for name in lengths
                      if lengths[name] in tied and _equal(values[name], defaults[name])]
        n = at_default[0] if len(tied) > 1 and at_default else tied[0]
    agreeing = ', '.join(name for name, size in lengths.items() if size == n)
    for name, value in values.items():
        if lengths.get(name, n) != n:
            raise ConfigError(f'{section}.{name}: expected {n} values like {agreeing}, '
                              f'got {lengths[name]}')
        object.__setattr__(config, name, vector(f'{section}.{name}', value, size=n))
    return n
