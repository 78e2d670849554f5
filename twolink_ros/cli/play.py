"""
Replay a bag onto the graph: its messages with their recorded timing, and its clock.

Runs the player node in this process (as ``ros2 run twolink_ros player`` would):
``twolink play BAG --rate 2 --topics /joint_states /reference --remap
/joint_states:=/replay/joint_states``. Ctrl-C stops it; otherwise it exits at the end
of the bag (never with --loop).
"""

from twolink_ros.core.errors import ConfigError


def add_arguments(p):
    """Arguments of ``twolink play``."""
    p.add_argument('bag', help='bag folder (rosbag2, MCAP or sqlite3)')
    p.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1)')
    p.add_argument('--topics', nargs='+', metavar='TOPIC',
                   help='play only these topics (default: all)')
    p.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                   help='skip the first S seconds of the bag')
    p.add_argument('--loop', action='store_true', help='play again and again')
    p.add_argument('--remap', nargs='+', action='extend', default=[], metavar='OLD:=NEW',
                   help='publish topic OLD as NEW (ROS remapping rule)')
    p.add_argument('--no-clock', action='store_true',
                   help="with --topics, do not add the bag's /clock")
    p.add_argument('--delay', type=float, default=0.0, metavar='S',
                   help='pause S seconds before the first message')
    p.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='S',
                   help='wait up to S seconds for a subscriber on every topic')


def ros_arguments(args):
    """Return the rclpy.init arguments and the player's parameter overrides for ``args``."""
    # Imported here: `twolink --help` and the offline subcommands need no rclpy.
    from rclpy.parameter import Parameter

    ros_args = ['twolink', '--ros-args']
    for rule in args.remap:
        if ':=' not in rule:
            raise ConfigError(f'--remap {rule!r}: expected OLD:=NEW')
        ros_args += ['-r', rule]
    # Overrides, not `-p`: a path or topic name then never goes through YAML parsing.
    params = [Parameter('bag', value=str(args.bag)),
              Parameter('rate', value=float(args.rate)),
              Parameter('start_offset', value=float(args.start_offset)),
              Parameter('loop', value=bool(args.loop)),
              Parameter('clock', value=not args.no_clock),
              Parameter('delay', value=float(args.delay)),
              Parameter('wait_for_subscribers', value=float(args.wait_for_subscribers))]
    if args.topics:
        params.append(Parameter('topics', value=list(args.topics)))
    return ros_args, params


def run(args) -> int:
    """``twolink play``: the player node until the bag ends (or Ctrl-C)."""
    from twolink_ros.ros.node_main import run as run_node
    from twolink_ros.ros.player_node import PlayerNode

    ros_args, params = ros_arguments(args)
    return run_node(lambda: PlayerNode(parameter_overrides=params), ros_args)
