"""
Console-script entry points of the nodes (``ros2 run twolink_ros <name>``).

The stop handlers (``stop.py``) go in before the node module, rclpy and numpy are
imported, so a signal during start-up is a clean stop too, not a KeyboardInterrupt
traceback from inside an import.
"""

import importlib

from twolink_ros.ros import stop

# Executable -> module whose main() runs the node.
NODES = {
    'plant': 'twolink_ros.ros.plant_node',
    'trajectory': 'twolink_ros.ros.trajectory_node',
    'disturbance': 'twolink_ros.ros.disturbance_node',
    'controller': 'twolink_ros.ros.controller_node',
    'recorder': 'twolink_ros.ros.recorder_node',
    'player': 'twolink_ros.ros.player_node',
}


def _main(name: str) -> int:
    stop.install()
    try:
        if stop.requested():
            return 0
        return importlib.import_module(NODES[name]).main()
    finally:
        stop.ignore()


def plant() -> int:
    """Run the plant simulator."""
    return _main('plant')


def trajectory() -> int:
    """Run the trajectory generator."""
    return _main('trajectory')


def disturbance() -> int:
    """Run the disturbance injector."""
    return _main('disturbance')


def controller() -> int:
    """Run the controller."""
    return _main('controller')


def recorder() -> int:
    """Run the recorder."""
    return _main('recorder')


def player() -> int:
    """Run the player."""
    return _main('player')
