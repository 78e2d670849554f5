"""
How every process of the package stops: a signal only asks, the loop then stops itself.

rclpy's own handlers (SignalHandlerOptions.ALL) shut the context down and Python's
default SIGINT handler raises KeyboardInterrupt wherever the main thread is: inside a
callback that the C++ EventsExecutor runs, that exception crosses pybind11 and aborts
the process (``Fatal Python error: Aborted``, exit -6), which is what a terminal's Ctrl-C
under ``ros2 launch`` (two SIGINTs) did. Here SIGINT, SIGTERM and SIGHUP only record
that a stop was asked for and call the registered callbacks (which set ``node.done``);
any number of them at any moment is safe. This module imports nothing heavy, so the
console scripts install the handlers before rclpy and numpy load (``entry.py``).

Start-up: a process takes these signals once Python has run its site packages and the
console script has called ``install`` (0.1-0.3 s here); before that the kernel applies
the default action. A supervisor closes that window with ``children_start_blocked``:
the child inherits the blocked mask, the signals stay pending, and ``install`` unblocks
them once the handlers are in (``twolink run`` does this; a shell cannot).

Supervised children: when ``SUPERVISOR_ENV`` names the PID of the parent (set by
``twolink run``), the child asks the kernel for SIGTERM when that parent dies
(PR_SET_PDEATHSIG), so no node outlives a SIGKILLed supervisor and the recorder still
closes its bag. The whole graph then stops at once: ``supervisor_gone`` tells a node not
to wait for readers that are stopping too.
"""

import contextlib
import ctypes
import os
import signal

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
SUPERVISOR_ENV = 'TWOLINK_SUPERVISOR_PID'
_PR_SET_PDEATHSIG = 1

_received = []      # signal numbers, in order of arrival
_callbacks = []


def requested() -> bool:
    """Tell whether a stop signal has arrived."""
    return bool(_received)


def first_signal():
    """Return the first stop signal received (a signal.Signals), or None."""
    return signal.Signals(_received[0]) if _received else None


def on_stop(callback) -> None:
    """Call ``callback()`` at every stop signal, and now if one has arrived already."""
    _callbacks.append(callback)
    if _received:
        callback()


def clear_callbacks() -> None:
    """Forget the registered callbacks (a node that is gone)."""
    _callbacks.clear()


def _handler(signum, frame):
    _received.append(signum)
    for callback in list(_callbacks):
        callback()


def install() -> bool:
    """Install the asking handlers for SIGINT, SIGTERM, SIGHUP; False off the main thread."""
    try:
        for sig in STOP_SIGNALS:
            signal.signal(sig, _handler)
    except ValueError:  # not the main thread (embedded in a test): leave them alone
        return False
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    _watch_supervisor()
    return True


@contextlib.contextmanager
def children_start_blocked():
    """Block the stop signals while children are started (they inherit the mask)."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def ignore() -> None:
    """Ignore further stop signals: the work is over, the interpreter is exiting."""
    # Python's finalisation resets handlers it installed to SIG_DFL, and tearing down
    # the DDS participant takes a while: a late SIGHUP or SIGINT would then kill the
    # process (exit -1 / -2) after a clean stop. SIG_IGN is left in place.
    try:
        for sig in STOP_SIGNALS:
            signal.signal(sig, signal.SIG_IGN)
    except ValueError:
        pass


def _supervisor() -> int:
    parent = os.environ.get(SUPERVISOR_ENV, '')
    return int(parent) if parent.isdigit() else 0


def supervisor_gone() -> bool:
    """Tell whether this process was started by a supervisor that has died since."""
    parent = _supervisor()
    return bool(parent) and os.getppid() != parent


def _watch_supervisor() -> None:
    if not _supervisor():
        return
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (AttributeError, OSError):
        return
    # The supervisor may have died before the request was made: then stop now.
    if supervisor_gone():
        _handler(signal.SIGTERM, None)
