"""Small validators shared by the config dataclasses; each names the bad field."""

from collections import Counter
from dataclasses import fields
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


def positive(name: str, value: float) -> float:
    """Return ``value`` if finite and > 0."""
    value = finite(name, value)
    if value <= 0.0:
        raise ConfigError(f'{name}: must be > 0, got {value}')
    return value


def non_negative(name: str, value: float) -> float:
    """Return ``value`` if finite and >= 0."""
    value = finite(name, value)
    if value < 0.0:
        raise ConfigError(f'{name}: must be >= 0, got {value}')
    return value


def integer(name: str, value, minimum=None) -> int:
    """Return ``value`` as int if it is a whole finite number (not a bool) >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f'{name}: expected an integer, got {value!r}')
    if not math.isfinite(value) or int(value) != value:
        raise ConfigError(f'{name}: expected an integer, got {value!r}')
    if minimum is not None and value < minimum:
        raise ConfigError(f'{name}: must be >= {minimum}, got {int(value)}')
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


def _equal(value, default) -> bool:
    try:
        return tuple(value) == tuple(default)
    except TypeError:
        return False


def per_joint(section: str, config, names, check=finite) -> int:
    """
    Validate the per-joint vectors ``names`` of dataclass ``config``: one length n; return n.

    n is the length most of them have (ties go to the fields left at their defaults: a
    default is what the user did not type; 2, the paper arm's, if every one is a
    number); a number is broadcast to n; any vector of another length is named. Each
    field is replaced by its tuple of floats, each passing ``check``.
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
        object.__setattr__(config, name, vector(f'{section}.{name}', value, size=n,
                                                check=check))
    return n
