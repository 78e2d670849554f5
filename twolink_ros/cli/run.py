"""
Run the node graph: one OS process per node, a bag of the run, and its report.

Starts the recorder first (unless --no-bag) and waits until it subscribes, then the
controller, disturbance injector, trajectory generator and plant, each as its own
process with the same params file. The plant waits for its peers (discovery), runs the
scenario and exits; then every other process is stopped by its PID. Ctrl-C stops them
all cleanly. Exit code is non-zero, naming the node, if any node failed.
"""

import datetime
import os
from pathlib import Path
import signal
import subprocess
import sys

import time

from twolink_ros.core.config import load_scenario
from twolink_ros.core.errors import TwolinkError
import yaml

BIN = Path(sys.executable).parent
NODES = ('controller', 'disturbance', 'trajectory', 'plant')


def add_arguments(p):
    """Arguments of ``twolink run``."""
    p.add_argument('config', help='params file, e.g. config/paper.yaml')
    p.add_argument('--duration', type=float, help='sim time to run [s] (default: config)')
    p.add_argument('--bag', help='bag folder to write (default: runs/<timestamp>/bag)')
    p.add_argument('--no-bag', action='store_true', help='do not record')
    p.add_argument('--no-report', action='store_true', help='do not write the report')
    p.add_argument('--controller', choices=['absmc', 'computed_torque', 'smc', 'pd_gravity'],
                   help='override the controller type of the config')
    p.add_argument('--compare', action='store_true',
                   help='run the scenario once per controller (ABSMC and every baseline), '
                        'record each, and write one comparison page')
    p.add_argument('--timeout', type=float, default=600.0,
                   help='give up after this many wall seconds [s]')


class Graph:
    """The child processes of one run, each logged to its own file, stopped by PID."""

    def __init__(self, log_dir: Path, env: dict):
        self.log_dir = log_dir
        self.env = env
        self.procs = {}

    def start(self, name: str, args: list):
        """Start console script ``name`` with ``args``; output goes to logs/<name>.log."""
        log = open(self.log_dir / f'{name}.log', 'w')
        exe = BIN / name
        self.procs[name] = (subprocess.Popen([str(exe), *args], stdout=log,
                                             stderr=subprocess.STDOUT, env=self.env,
                                             stdin=subprocess.DEVNULL), log)

    def failed(self):
        """Names of processes that exited with a non-zero code."""
        return [n for n, (p, _) in self.procs.items() if p.poll() not in (None, 0)]

    def stop(self, name: str, timeout: float = 10.0):
        """SIGINT by PID, then SIGTERM, then SIGKILL if it will not stop."""
        proc, log = self.procs[name]
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if proc.poll() is not None:
                break
            os.kill(proc.pid, sig)
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                continue
        log.close()

    def stop_all(self):
        """Stop every process, the recorder last so it sees everything."""
        order = [n for n in self.procs if n != 'recorder'] + (
            ['recorder'] if 'recorder' in self.procs else [])
        for name in order:
            self.stop(name)

    def tail(self, name: str, lines: int = 5) -> str:
        """Last lines of a node's log."""
        text = (self.log_dir / f'{name}.log').read_text(errors='replace').splitlines()
        return '\n'.join(text[-lines:])


def _overrides(args, scenario, folder: Path) -> Path:
    # Node-specific entries of a params file beat `-p`, so overrides go in a second file.
    plant = {'duration': args.duration if args.duration is not None else scenario.duration,
             'wait_for_subscribers': 2 if args.record else 1}
    body = {'plant': {'ros__parameters': plant}}
    if args.controller:
        body['controller'] = {'ros__parameters': {'type': args.controller}}
    path = folder / 'overrides.yaml'
    path.write_text(yaml.safe_dump(body))
    return path


def _wait_for_recorder(graph: Graph, timeout: float = 30.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if graph.failed():
            raise TwolinkError('recorder failed to start:\n' + graph.tail('recorder'))
        if 'recording' in (graph.log_dir / 'recorder.log').read_text(errors='replace'):
            return
        time.sleep(0.1)
    raise TwolinkError(f'recorder not ready after {timeout:g} s:\n' + graph.tail('recorder'))


def run_graph(config, duration=None, bag=None, controller=None, timeout=600.0,
              record=True, out_dir=None):
    """Run the graph for ``config``; return (exit code, bag path or None, log folder)."""
    args = type('Args', (), {'duration': duration, 'controller': controller, 'record': record})
    scenario = load_scenario(config)
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    out = Path(out_dir) if out_dir else (Path(bag).parent if bag else Path('runs') / stamp)
    bag_path = Path(bag) if bag else out / 'bag'
    log_dir = out / (f'{bag_path.name}-logs' if bag else 'logs')
    if bag is None and out_dir is None and out.exists():
        out = out.with_name(out.name + f'-{os.getpid()}')
        bag_path, log_dir = out / 'bag', out / 'logs'
    log_dir.mkdir(parents=True, exist_ok=True)
    if record and bag_path.exists():
        raise TwolinkError(f'{bag_path}: already exists; choose another --bag')
    overrides = _overrides(args, scenario, log_dir)
    ros_args = ['--ros-args', '--params-file', str(Path(config).resolve()),
                '--params-file', str(overrides.resolve())]
    graph = Graph(log_dir, dict(os.environ))
    code = 0
    try:
        if record:
            graph.start('recorder', ros_args + ['-p', f'bag:={bag_path.resolve()}'])
            _wait_for_recorder(graph)
        for name in NODES:
            graph.start(name, ros_args)
        code = _supervise(graph, timeout, scenario if duration is None else None,
                          duration if duration is not None else scenario.duration)
    except KeyboardInterrupt:
        print('\ninterrupted: stopping every node', file=sys.stderr)
        code = 130
    finally:
        graph.stop_all()
    failed = [n for n in graph.failed() if n != 'plant' or code == 0]
    if failed and code == 0:
        for name in failed:
            print(f'node {name} failed:\n{graph.tail(name)}', file=sys.stderr)
        code = 1
    return code, (bag_path if record else None), log_dir


def _supervise(graph: Graph, timeout: float, scenario, duration: float) -> int:
    plant, _ = graph.procs['plant']
    start = time.monotonic()
    while True:
        code = plant.poll()
        if code is not None:
            if code != 0:
                print(f'node plant failed (exit {code}):\n{graph.tail("plant")}',
                      file=sys.stderr)
                return 1
            return 0
        early = [n for n in graph.failed() if n != 'plant']
        others = [n for n, (p, _) in graph.procs.items() if n != 'plant' and p.poll() is not None]
        if early or others:
            for name in others:
                print(f'node {name} stopped during the run:\n{graph.tail(name)}',
                      file=sys.stderr)
            return 1
        if time.monotonic() - start > timeout:
            print(f'timeout after {timeout:g} s; plant log:\n{graph.tail("plant")}',
                  file=sys.stderr)
            return 1
        _progress(graph, duration)
        time.sleep(0.2)


def _progress(graph: Graph, duration: float):
    if not sys.stderr.isatty():
        return
    last = graph.tail('plant', 1)
    if 't = ' in last:
        print(f'\r{last.split("]: ")[-1][:70]:70s}', end='', file=sys.stderr, flush=True)


CONTROLLERS = ('absmc', 'computed_torque', 'smc', 'pd_gravity')


def run_comparison(args) -> int:
    """Run the graph once per controller into runs/<stamp>/<controller>/, then compare."""
    from twolink_ros.cli.compare import write_comparison
    root = Path(args.bag) if args.bag else Path('runs') / (
        datetime.datetime.now().strftime('%Y%m%d-%H%M%S') + '-compare')
    bags = {}
    for kind in CONTROLLERS:
        print(f'{kind}: running the graph', file=sys.stderr)
        code, bag, logs = run_graph(args.config, args.duration, None, kind, args.timeout,
                                    out_dir=root / kind)
        if code != 0:
            print(f'{kind}: the run failed; logs in {logs}', file=sys.stderr)
            return code
        bags[kind] = bag
    comparison = write_comparison(bags, root / 'comparison')
    print(comparison.table)
    print(f'bags: {", ".join(str(b) for b in bags.values())}')
    print(f'comparison: {comparison.out_dir}')
    return 0


def run(args) -> int:
    """``twolink run``: the graph, the bag, the report."""
    if args.compare:
        if args.no_bag or args.controller:
            raise TwolinkError('--compare records every controller; it takes neither '
                               '--no-bag nor --controller')
        return run_comparison(args)
    code, bag, logs = run_graph(args.config, args.duration, args.bag, args.controller,
                                args.timeout, record=not args.no_bag)
    print(f'logs: {logs}')
    if bag is not None:
        print(f'bag: {bag}')
    if code == 0 and bag is not None and not args.no_report:
        try:
            from twolink_ros.cli.report import write_report
        except ImportError:
            return code
        report_dir = bag.parent / 'report'
        write_report(bag, report_dir, label=args.controller or load_scenario(
            args.config).controller.kind, config=args.config)
        print(f'report: {report_dir}')
    return code
