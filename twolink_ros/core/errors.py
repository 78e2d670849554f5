"""Project exceptions; all subclass ValueError so callers can catch them as such."""


class TwolinkError(ValueError):
    """Base class for every error raised by twolink_ros on bad input."""


class ConfigError(TwolinkError):
    """A configuration or gain value is invalid; the message names the field."""


class InputError(TwolinkError):
    """A runtime input (state, reference, command) is malformed or non-finite."""
