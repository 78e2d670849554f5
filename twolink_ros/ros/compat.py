"""
The private rclpy APIs the package needs, in one place (rclpy 7.x of Jazzy).

rclpy has no public equivalent of these; test/test_compat.py checks that the installed
rclpy still has each and that it still does what the package relies on. No other
module touches them (the same test checks the sources).

- ``time_source(node)``: a node's TimeSource (``node._time_source``), so that a node
  that takes or publishes /clock itself can drop the TimeSource's second /clock reader.
- ``parameter_overrides(node)``: the --params-file / -p values of a node before they are
  declared (``node._parameter_overrides``), to convert YAML integers for DOUBLE
  parameters.
- ``take_serialized(subscription)``: take one message as CDR bytes without a callback
  (``subscription.handle.take_message``), for the recorder's batched takes.
"""

from typing import Any, Dict, Optional


def time_source(node) -> Optional[Any]:
    """Return ``node``'s TimeSource, or None if this rclpy keeps it elsewhere."""
    source = getattr(node, '_time_source', None)
    return source if hasattr(source, 'clock_callback') else None


def parameter_overrides(node) -> Dict[str, Any]:
    """Return the node's overrides {name: rclpy Parameter}, modifiable in place."""
    return node._parameter_overrides


def take_serialized(subscription) -> Optional[bytes]:
    """Take one message of a raw subscription as CDR bytes; None if none is waiting."""
    with subscription.handle:
        taken = subscription.handle.take_message(subscription.msg_type, True)
    return None if taken is None else taken[0]
