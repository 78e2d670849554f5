"""
The launch's processes as the launch starts them, stopped by Ctrl-C at every moment.

Each node runs as ``ros2 launch`` runs it (launch_plan: its prefix, executable, params
files and the dicts launch writes into params files of their own, node-specific), in
this worker's DDS domain; a terminal's Ctrl-C is SIGINT to every process. Moments: in
the start-up (while Python starts), mid-run, and during the report step. Also: a node's
``--help`` is help, not a run.
"""

import os
from pathlib import Path
import signal
import subprocess
import time

import pytest
from support import ROOT
from twolink_ros.bag.paths import report_folder
from twolink_ros.ros import launch_plan as lp
from twolink_ros.runtime import executables
import yaml

NODES = ('recorder', 'plant', 'trajectory', 'disturbance', 'controller', 'player')


@pytest.mark.parametrize('name', NODES)
def test_help_is_help_and_starts_nothing(name, tmp_path):
    proc = subprocess.run([str(executables.executable(name)), '--help'], cwd=tmp_path,
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f'usage: ros2 run twolink_ros {name} [--ros-args')
    assert '\n  ' in proc.stdout and proc.stderr == ''  # its parameters, no node log
    assert list(tmp_path.iterdir()) == []  # no bag


def _command(spec, folder: Path) -> list:
    """Return the command launch_ros builds for ``spec`` (a dict: a params file of its own)."""
    args = [*spec.prefix, str(executables.executable(spec.executable)), '--ros-args',
            '-r', f'__node:={spec.name}']
    for i, params in enumerate(spec.parameters):
        if isinstance(params, dict):
            path = folder / f'{spec.name}_{i}.yaml'
            path.write_text(yaml.safe_dump({f'/{spec.name}': {'ros__parameters': params}}))
            params = path
        args += ['--params-file', str(params)]
    return args


class Started:
    """The plan's processes, started together, each in its own group (signalled by PID)."""

    def __init__(self, plan, folder: Path):
        self.procs = {}
        self.logs = {}
        for name, spec in plan.nodes.items():
            self.logs[name] = open(folder / f'{name}.log', 'w+')
            self.procs[name] = subprocess.Popen(
                _command(spec, folder), cwd=folder, stdout=self.logs[name],
                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, process_group=0)

    def output(self, name) -> str:
        """Return what ``name`` printed so far."""
        self.logs[name].flush()
        self.logs[name].seek(0)
        return self.logs[name].read()

    def interrupt(self):
        """Ctrl-C as a terminal sends it, and then launch's own SIGINT to each."""
        for _ in range(2):
            for proc in self.procs.values():
                if proc.poll() is None:
                    os.kill(proc.pid, signal.SIGINT)

    def wait(self, timeout=60.0) -> dict:
        """Return name -> exit code; kill what is left after ``timeout``."""
        deadline = time.monotonic() + timeout
        codes = {}
        for name, proc in self.procs.items():
            try:
                codes[name] = proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                codes[name] = f'hung: {proc.wait(timeout=10)}'
        return codes

    def close(self):
        """Stop anything left (a failed assertion), close the logs."""
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)
        for log in self.logs.values():
            log.close()


@pytest.fixture
def started():
    runs = []

    def start(plan, folder):
        runs.append(Started(plan, folder))
        return runs[-1]
    yield start
    for run in runs:
        run.close()


def _plan(folder, **arguments):
    return lp.plan(arguments, str(ROOT), folder=folder)


def _assert_clean(run, codes):
    for name, code in codes.items():
        out = run.output(name)
        assert code == 0, f'{name}: exit {code}\n{out[-3000:]}'
        assert 'Fatal Python error' not in out and 'Traceback' not in out, out[-3000:]


@pytest.mark.parametrize('delay', [0.02, 0.05, 0.15])
def test_ctrl_c_while_the_nodes_start(delay, tmp_path, started):
    """SIGINT while Python starts: kept pending until the handlers are in; exit 0."""
    run = started(_plan(tmp_path, duration='1.0', report='false'), tmp_path)
    time.sleep(delay)  # the moment of the Ctrl-C
    run.interrupt()
    _assert_clean(run, run.wait())


@pytest.fixture(scope='module')
def interrupted_run(tmp_path_factory):
    """Interrupt a lockstep run mid-run; return (plan, exit codes, outputs)."""
    folder = tmp_path_factory.mktemp('midrun')
    plan = _plan(folder, duration='30.0')
    run = Started(plan, folder)
    try:
        # The moment of the Ctrl-C: a second of sim time into the run (the plant's first
        # progress line), so that the bag holds whole steps however loaded the machine.
        deadline = time.monotonic() + 90.0
        while 't = 1.0 s' not in run.output('plant') and time.monotonic() < deadline:
            time.sleep(0.1)
        assert 't = 1.0 s' in run.output('plant'), run.output('plant')[-3000:]
        run.interrupt()
        codes = run.wait()
        yield plan, codes, {name: run.output(name) for name in run.procs}
    finally:
        run.close()


def test_ctrl_c_mid_run_closes_the_bag(interrupted_run):
    plan, codes, outputs = interrupted_run
    for name, code in codes.items():
        assert code == 0, f'{name}: exit {code}\n{outputs[name][-3000:]}'
    assert (Path(plan.bag) / 'metadata.yaml').is_file(), outputs['recorder'][-3000:]
    assert lp.after_exit(plan, 'recorder', 0, True) == lp.Then(lp.LOG, plan.report_hint())


@pytest.mark.parametrize('delay', [0.05, 1.0])
def test_ctrl_c_in_the_report_step_leaves_nothing(delay, interrupted_run):
    """The report, started as the launch starts it, stopped in its start-up or mid-way."""
    plan, _, _ = interrupted_run
    out = Path(plan.report_dir)
    proc = subprocess.Popen(plan.report_command, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, process_group=0)
    time.sleep(delay)
    for _ in range(2):  # the terminal's, then launch's
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGINT)
    text, _ = proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.skip(f'the report was written within {delay:g} s: nothing to interrupt')
    assert proc.returncode in lp.INTERRUPTED, text
    assert 'Fatal Python error' not in text and 'Traceback' not in text, text
    assert not out.exists(), sorted(out.iterdir())
    assert lp.after_exit(plan, lp.REPORT, proc.returncode, True) == lp.Then(
        lp.LOG, plan.report_hint())


def test_report_after_an_interrupted_one(interrupted_run):
    plan, _, _ = interrupted_run
    proc = subprocess.run(plan.report_command + ['--no-figures'], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert (report_folder(plan.bag) / 'report.md').is_file()
