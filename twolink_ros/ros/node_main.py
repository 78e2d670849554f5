"""The one start/shutdown helper every node's ``main`` calls (Jazzy pattern)."""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from twolink_ros.core.errors import ConfigError


def run(node_factory, args=None) -> int:
    """
    Init rclpy, build the node, spin until Ctrl-C / SIGTERM / shutdown, clean up.

    A ConfigError at start-up (bad parameter) is printed on one line and gives exit
    code 2, as the CLI does. ``node_factory`` may define ``finish()``, called once after
    spinning stops (for example to close a bag), and may set ``done`` to stop spinning
    and ``exit_code`` to report failure.
    """
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = node_factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        # A node sets `done` when its work is over (the plant at the end of a run).
        while rclpy.ok() and not getattr(node, 'done', False):
            try:
                executor.spin_once(timeout_sec=0.2)
            except Exception:
                # A signal shut the context down mid-callback; that is a normal stop.
                if rclpy.ok():
                    raise
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ConfigError as err:
        print(f'error: {err}', file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            finish = getattr(node, 'finish', None)
            if finish is not None:
                finish()
            code = code or getattr(node, 'exit_code', 0)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
