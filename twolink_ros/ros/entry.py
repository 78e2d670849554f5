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


def _entry(name: str):
    def main() -> int:
        return _main(name)
    main.__name__ = name
    main.__doc__ = f'Run the {name} node.'
    return main


plant, trajectory, disturbance, controller, recorder, player = (
    _entry(name) for name in NODES)
