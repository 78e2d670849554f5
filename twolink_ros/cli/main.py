"""``twolink`` entry point: one subcommand per module, imported only when used."""

import argparse
import importlib
import sys

from twolink_ros.core.errors import TwolinkError

# subcommand -> (module, one-line help); each module defines add_arguments(p) and run(args).
COMMANDS = {
    'sim': ('twolink_ros.cli.sim', 'run the closed loop offline (no ROS graph)'),
    'run': ('twolink_ros.cli.run', 'run the node graph, one process per node, record a bag'),
    'play': ('twolink_ros.cli.play', 'replay a bag onto the graph'),
    'report': ('twolink_ros.cli.report', 'paper figures and metrics from a bag'),
    'compare': ('twolink_ros.cli.compare', 'ABSMC and the baselines side by side'),
    'sweep': ('twolink_ros.cli.sweep', 'batched robustness sweep offline'),
    'bag': ('twolink_ros.cli.bag', 'bag info; reindex a cut bag (as ros2 bag reindex)'),
}


def build_parser() -> argparse.ArgumentParser:
    """Parser with every subcommand whose module is present."""
    parser = argparse.ArgumentParser(prog='twolink', description=__doc__)
    sub = parser.add_subparsers(dest='command', required=True)
    for name, (module, help_text) in COMMANDS.items():
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as err:
            if err.name != module:
                raise
            continue
        p = sub.add_parser(name, help=help_text, description=mod.__doc__)
        mod.add_arguments(p)
        p.set_defaults(handler=mod.run)
    return parser


def main(argv=None) -> int:
    """Parse, dispatch; bad input gives a one-line error and exit code 2."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except TwolinkError as err:
        print(f'twolink {args.command}: error: {err}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # Output piped into `head` and the like: not an error of ours.
        sys.stderr.close()
        return 0


if __name__ == '__main__':
    sys.exit(main())
