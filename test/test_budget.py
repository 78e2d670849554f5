"""
Bounded memory and time: estimates before allocating, refusals, signals during a sweep.

Every command runs as a real process under an address-space limit (``RLIMIT_AS``) so
that a regression fails with MemoryError instead of starving the machine; the limits
the refusals are tested against are small ``--max-memory`` / $TWOLINK_MAX_MEMORY values,
never a real allocation of the refused size. Signals are real: SIGINT and SIGTERM to the
sweep alone and to its whole process group (as a terminal sends Ctrl-C), and SIGKILL;
the worker processes are found in /proc and must all be gone afterwards.
"""

import dataclasses
import os
from pathlib import Path
import resource
import select
import shutil
import signal
import subprocess
import sys
import time

import pytest

from support import ProcessGroup
from twolink_ros.runtime import budget
from twolink_ros.runtime import procfs

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / 'config' / 'paper.yaml'
ADDRESS_SPACE = 3 << 30  # per process; today's code hit MemoryError under it, not 24 GB


def _limit_address_space():
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))


def twolink(*args, env=None, timeout=120):
    """Run ``twolink ARGS`` under the address-space limit; (rc, stdout, stderr)."""
    proc = subprocess.run([sys.executable, '-m', 'twolink_ros.cli.main', *map(str, args)],
                          cwd=ROOT, env={**os.environ, **(env or {})}, capture_output=True,
                          text=True, timeout=timeout, preexec_fn=_limit_address_space)
    return proc.returncode, proc.stdout, proc.stderr


def one_line_error(rc, err, *words):
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in err, err
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


# -- the budget itself ------------------------------------------------------------------

@pytest.mark.parametrize('text, size', [('2G', 2 << 30), ('512M', 512 << 20),
                                        ('1.5GB', 3 << 29), ('800MiB', 800 << 20),
                                        ('100k', 100 << 10), ('123456', 123456)])
def test_parse_size(text, size):
    assert budget.parse_size('--max-memory', text) == size


@pytest.mark.parametrize('text', ['', 'G', 'lots', '-1G', '0', 'nanM', 'infG', '2X'])
def test_parse_size_refuses_naming_the_flag(text):
    with pytest.raises(budget.BudgetError, match='--max-memory'):
        budget.parse_size('--max-memory', text)


def test_available_memory_is_the_smallest_source(tmp_path):
    meminfo = tmp_path / 'meminfo'
    meminfo.write_text('MemTotal:       16000000 kB\nMemAvailable:    8000000 kB\n')
    cgroup = tmp_path / 'cg'
    cgroup.mkdir()
    assert budget.available_memory(meminfo, cgroup) == (8000000 * 1024, 'MemAvailable')
    (cgroup / 'memory.max').write_text('3000000000\n')
    (cgroup / 'memory.current').write_text('1000000000\n')
    assert budget.available_memory(meminfo, cgroup) == (2000000000, 'the cgroup memory.max')
    (cgroup / 'memory.max').write_text('max\n')
    assert budget.available_memory(meminfo, cgroup)[1] == 'MemAvailable'
    assert budget.available_memory(tmp_path / 'none', tmp_path / 'none') == (None, '')


def test_limit_flag_wins_over_environment_over_default(monkeypatch):
    env = {budget.ENV: '300M'}
    assert budget.memory_limit('1G', env) == budget.Limit(1 << 30, '--max-memory')
    assert budget.memory_limit(None, env) == budget.Limit(300 << 20, budget.ENV)
    # The machine's own figure: MemAvailable moves between two reads while other tests run.
    free, _ = budget.available_memory()
    default = budget.memory_limit(None, {})
    assert 0.9 * budget.FRACTION * free < default.size < 1.1 * budget.FRACTION * free
    assert 'half of' in default.source
    monkeypatch.setattr(budget, 'available_memory', lambda: (3 << 30, 'MemAvailable'))
    assert budget.memory_limit(None, {}) == budget.Limit(int(budget.FRACTION * (3 << 30)),
                                                         'half of MemAvailable 3 GB')


def test_check_memory_says_estimate_limit_and_how_to_shrink():
    limit = budget.Limit(100 << 20, '--max-memory')
    budget.check_memory(100 << 20, limit, 'the run', 'shorten it')
    budget.check_memory(1 << 50, None, 'the run', 'shorten it')  # limit unknown: no check
    with pytest.raises(budget.BudgetError) as err:
        budget.check_memory(3 << 30, limit, 'the run', 'shorten it', seconds=7200.0)
    text = str(err.value)
    assert '\n' not in text
    for word in ('3 GB', '2 h', '100 MB', '--max-memory', 'shorten it', budget.ENV):
        assert word in text, text


def test_estimates_scale_with_the_run():
    assert budget.sim_bytes(999) == 1000 * budget.SIM_BYTES_PER_STEP
    assert budget.sim_bytes(999, outputs=True) == 1000 * budget.SIM_OUT_BYTES_PER_STEP
    # The sweep keeps metrics, not series: the run length does not count.
    assert budget.batch_bytes(63, 10 ** 9) == budget.batch_bytes(63, 10) == 63 * 6144
    assert budget.batch_bytes(2, 9, record=True) > budget.batch_bytes(2, 9)


# -- twolink sim ------------------------------------------------------------------------

def test_sim_of_a_million_seconds_is_refused_with_the_estimate():
    """The issue's case: 1e9 steps were 24 GB and the OOM killer; now one line, exit 2."""
    rc, out, err = twolink('sim', PAPER, '--duration', '1e6', timeout=60)
    line = one_line_error(rc, err, 'would need about', 'GB', '--duration', '--max-memory')
    assert out == '' and 'limit' in line


def test_sim_above_max_memory_is_refused_with_the_duration_that_fits():
    rc, _, err = twolink('sim', PAPER, '--duration', '1000', '--max-memory', '10M')
    line = one_line_error(rc, err, '1000001 steps', '10 MB (--max-memory)', 'about')
    fits = float(line.split('--duration ')[1].split(' s')[0])
    assert 0.5 * 10e6 / budget.SIM_BYTES_PER_STEP / 1000 < fits < 1000
    # The hint is true: the suggested duration runs under the same limit.
    rc, out, err = twolink('sim', PAPER, '--duration', str(fits), '--max-memory', '10M',
                           '--json', timeout=300)
    assert rc == 0, err


def test_sim_limit_from_the_environment():
    rc, _, err = twolink('sim', PAPER, '--duration', '1e5', env={budget.ENV: '50M'})
    one_line_error(rc, err, budget.ENV, '50 MB')


def test_sim_bad_max_memory_is_one_line():
    rc, _, err = twolink('sim', PAPER, '--max-memory', 'lots')
    one_line_error(rc, err, '--max-memory', 'lots')


def test_sim_out_larger_than_the_free_disk_is_refused(tmp_path):
    free = shutil.disk_usage(tmp_path).free
    steps = 2 * free // budget.CSV_BYTES_PER_STEP
    memory = budget.format_bytes(4 * budget.sim_bytes(steps, outputs=True)).replace(' ', '')
    out = tmp_path / 'out'
    rc, _, err = twolink('sim', PAPER, '--duration', steps / 1000.0, '--out', out,
                         '--max-memory', memory.rstrip('B'))
    one_line_error(rc, err, 'series.csv', 'free in', '--duration')
    assert not out.exists()


def _sigint_ignored():
    # As a background job of a non-interactive shell (or `nohup ... &`) starts.
    _limit_address_space()
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.parametrize('sig, code, start', [
    (signal.SIGINT, 130, _limit_address_space), (signal.SIGTERM, 143, _limit_address_space),
    (signal.SIGINT, 130, _sigint_ignored)])
def test_sim_stops_on_a_signal_with_one_line(sig, code, start):
    group = ProcessGroup()
    try:
        proc = group.start([sys.executable, '-m', 'twolink_ros.cli.main', 'sim', str(PAPER),
                            '--duration', '300', '--json'], start_new_session=True,
                           preexec_fn=start)
        first = proc.stdout.readline()  # the estimate: the run starts right after it
        time.sleep(1.0)
        assert proc.poll() is None, first + proc.stdout.read()
        os.killpg(proc.pid, sig)
        out = first + proc.communicate(timeout=30)[0]
    finally:
        group.stop_all()
    assert proc.returncode == code, out
    lines = out.strip().splitlines()
    name = signal.Signals(sig).name
    assert 'Traceback' not in out and len(lines) == 2, out
    assert lines[0].startswith('twolink sim: 300001 steps: about '), out  # the estimate
    assert lines[1].startswith(f'twolink sim: interrupted by {name} at '), out


# -- twolink sweep: sizes and arguments ----------------------------------------------------

@pytest.mark.parametrize('n', ['1000000', '1e20'])
def test_huge_grid_is_refused_before_allocating(n):
    rc, out, err = twolink('sweep', PAPER, '--mass-scale', '0.5', '1000', n, '--max-memory',
                           '1G', timeout=60)
    one_line_error(rc, err, 'points', 'fewer points', '--max-memory')
    assert out == ''


def test_issue_grid_under_the_default_limit_is_refused_or_bounded():
    """``--mass-scale 0.5 1000 1000000`` in a 3 GB address space: refused, not swapped."""
    rc, _, err = twolink('sweep', PAPER, '--mass-scale', '0.5', '1000', '1000000',
                         timeout=60)
    one_line_error(rc, err, '1000000 points', 'limit')


@pytest.mark.parametrize('extra, word', [
    (['--mass-scale', '0.5', '1', 'nan'], '--mass-scale'),
    (['--pulse', '0', '1', 'inf'], '--pulse'),
    (['--k2', '1', '2', '-1'], '--k2'),
    (['--settle', 'nan', '--duration', '4'], '--settle'),
    (['--settle', '-1', '--duration', '4'], '--settle'),
    (['--workers', '0'], '--workers'),
    (['--max-memory', '0'], '--max-memory'),
    (['--substeps', '0'], '--substeps'),
    (['--substeps', '2000'], '--substeps'),  # the plant's own bound
])
def test_sweep_bad_arguments_are_one_line(extra, word):
    rc, out, err = twolink('sweep', PAPER, '--quiet', *extra, timeout=60)
    one_line_error(rc, err, word)
    assert out == ''


def test_sweep_refuses_a_config_that_runs_until_stopped(tmp_path):
    config = tmp_path / 'forever.yaml'
    config.write_text(PAPER.read_text().replace('duration: 20.0 ', 'duration: 0.0 '))
    rc, _, err = twolink('sweep', config, '--quiet', timeout=60)
    one_line_error(rc, err, 'plant.duration', 'until stopped')


def test_sweep_of_a_million_seconds_runs_in_bounded_memory():
    """Its memory does not grow with the duration; it says how long it would take."""
    with _sweep('--duration', '1e6', '--chunk', '32') as (proc, group):
        _wait_for_workers(proc)
        first = _first_line(proc, timeout=120)  # the estimate: the cluster has started
        assert proc.poll() is None, first + proc.stdout.read()
        os.killpg(proc.pid, signal.SIGINT)
        out = first + proc.communicate(timeout=30)[0]
    assert proc.returncode == 130, out
    lines = out.strip().splitlines()
    assert 'points x 1000000001 steps' in lines[0] and 'about' in lines[0], out
    assert 'Traceback' not in out, out


# -- twolink sweep: signals ------------------------------------------------------------------

@pytest.mark.parametrize('sig, to_group, code', [
    (signal.SIGINT, True, 130), (signal.SIGINT, False, 130),
    (signal.SIGTERM, True, 143), (signal.SIGTERM, False, 143)])
def test_sweep_stops_on_a_signal_with_its_workers(sig, to_group, code):
    """Ctrl-C in a terminal (SIGINT to the group), SIGINT or SIGTERM by PID."""
    with _sweep('--duration', '200', '--workers', '2', '--chunk', '32') as (proc, group):
        workers = _wait_for_workers(proc)
        time.sleep(1.0)
        (os.killpg if to_group else os.kill)(proc.pid, sig)
        out = proc.communicate(timeout=30)[0]
        assert proc.returncode == code, out
        assert 'Traceback' not in out and 'KeyboardInterrupt' not in out, out
        name = signal.Signals(sig).name
        assert out.strip().splitlines()[-1].startswith(
            f'twolink sweep: interrupted by {name}'), out
        assert _alive(workers, timeout=5.0) == [], out


def test_sigkilled_sweep_leaves_no_worker():
    with _sweep('--duration', '200', '--workers', '2', '--chunk', '32') as (proc, group):
        workers = _wait_for_workers(proc)
        os.kill(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=30)
        assert _alive(workers, timeout=5.0) == []


class _sweep:
    """``twolink sweep`` in its own session (a process group, as a terminal job)."""

    def __init__(self, *args):
        self.args = args
        self.group = ProcessGroup()
        self.workers = []

    def __enter__(self):
        self.proc = self.group.start(
            [sys.executable, '-m', 'twolink_ros.cli.main', 'sweep', str(PAPER), *self.args],
            start_new_session=True, preexec_fn=_limit_address_space)
        self.proc.workers = self.workers
        return self.proc, self.group

    def __exit__(self, *exc):
        for pid in self.workers:  # a regression must not leave them computing
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self.group.stop_all()


def _wait_for_workers(proc, timeout=60.0, count=2):
    """Return the PIDs of the sweep's children once ``count`` Dask workers are among them."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        kids = procfs.children(proc.pid)
        if sum('spawn_main' in _cmdline(pid) for pid in kids) >= count:
            proc.workers += kids
            return kids
        time.sleep(0.05)
    raise AssertionError(f'no worker process appeared (rc {proc.poll()}): '
                         f'{proc.stdout.read() if proc.poll() is not None else ""}')


def _first_line(proc, timeout) -> str:
    """Return the first line ``proc`` writes (within ``timeout`` s, else what came)."""
    ready, _, _ = select.select([proc.stdout], [], [], timeout)
    return proc.stdout.readline() if ready else ''


def _cmdline(pid) -> str:
    try:
        return Path(f'/proc/{pid}/cmdline').read_text()
    except OSError:  # ended meanwhile
        return ''


def _alive(pids, timeout):
    """Return the PIDs of ``pids`` still running (not zombies) after up to ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        alive = [pid for pid in pids if procfs.running(pid)]
        if not alive or time.monotonic() > deadline:
            return alive
        time.sleep(0.05)


# -- a recorded run: the bag on its disk, the report in memory ----------------------------

def test_run_whose_bag_would_not_fit_is_refused_before_any_process(tmp_path):
    bag = tmp_path / 'bag'
    rc, _, err = twolink('run', PAPER, '--duration', '1e12', '--bag', bag)
    line = one_line_error(rc, err, 'the bag and report of 1e+12 s at 1000 Hz', 'free in',
                          '--bag', '--no-report')
    fits = float(line.split('--duration ')[1].split(' s')[0])
    free = shutil.disk_usage(tmp_path).free
    per_step = budget.bag_bytes_per_step(2) + budget.csv_bytes(0, 2)
    fixed = budget.bag_bytes(-1, 2) + budget.report_disk_bytes(-1, 2)
    assert fits * 1000 * per_step + fixed == pytest.approx(free, rel=0.01)
    assert not list(tmp_path.iterdir())  # no bag, no log folder: nothing started


def test_run_whose_report_would_not_fit_is_refused_with_its_fix(tmp_path):
    rc, _, err = twolink('run', PAPER, '--duration', '100', '--bag', tmp_path / 'bag',
                         '--max-memory', '50M')
    line = one_line_error(rc, err, 'the report of 100 s', '50 MB (--max-memory)',
                          '--no-report')
    fits = float(line.split('--duration ')[1].split(' s')[0])
    assert fits * 1000 * budget.report_bytes(0, 2) == pytest.approx(50 << 20, rel=0.01)
    rc, _, err = twolink('run', PAPER, '--duration', '100', '--bag', tmp_path / 'bag',
                         env={budget.ENV: '50M'})
    one_line_error(rc, err, 'the report of 100 s', budget.ENV)
    assert not list(tmp_path.iterdir())


def test_report_and_compare_of_a_bag_above_the_limit_are_refused_before_reading(tmp_path):
    from bag_support import write_result_bag
    from twolink_ros.core.simulation import simulate
    from twolink_ros.formats.params_file import load_scenario
    scenario = dataclasses.replace(load_scenario(PAPER), duration=1.0)
    bag = write_result_bag(simulate(scenario), tmp_path / 'bag')
    rc, _, err = twolink('report', bag, '--no-figures', '--max-memory', '1M')
    one_line_error(rc, err, f'reading {bag} (1001 joint states of 2 joints)',
                   '1 MB (--max-memory)')
    assert not (tmp_path / 'bag-report').exists()
    mcap, = bag.glob('*.mcap')  # the storage file named instead of the folder
    rc, _, err = twolink('report', mcap, '--out', tmp_path / 'r', '--max-memory', '1M')
    one_line_error(rc, err, f'reading {bag} (1001 joint states')
    rc, _, err = twolink('compare', bag, bag, '--labels', 'a', 'b', '--out', tmp_path / 'c',
                         '--max-memory', '1M')
    one_line_error(rc, err, f'reading {bag} (1001 joint states', '1 MB (--max-memory)')
    assert not (tmp_path / 'c').exists()
    rc, out, err = twolink('report', bag, '--no-figures', '--max-memory', '500M')
    assert rc == 0, err


def test_run_timeout_by_default_follows_the_duration():
    from twolink_ros.cli import run
    assert run.default_timeout(0) is None  # until stopped, as the run says when it starts
    assert run.default_timeout(20) == run.DEFAULT_TIMEOUT
    assert run.default_timeout(3600) == 3600 * run.TIMEOUT_PER_SIM_SECOND


def test_run_max_memory_is_the_limit_of_its_report_too(tmp_path):
    # The environment's limit would refuse the report; --max-memory raises it for the
    # check before the run and for the report after it.
    bag = tmp_path / 'bag'
    rc, out, err = twolink('run', PAPER, '--duration', '0.3', '--bag', bag, '--isolated',
                           '--max-memory', '500M', env={budget.ENV: '100K'}, timeout=240)
    assert rc == 0, out + err
    assert (tmp_path / 'bag-report' / 'report.md').is_file(), out + err


# -- a recorded run on a small disk: the bag and its report (root: tmpfs) ---------------

def _small_disk(tmp_path, size):
    from test_bag_reindex import _can_mount, _mount_tmpfs
    why = _can_mount()
    if why:
        pytest.skip(why)
    disk = tmp_path / 'disk'
    disk.mkdir()
    _mount_tmpfs(disk, size)
    return disk


def test_run_disk_check_counts_the_report_and_its_advice_completes(tmp_path):
    disk = _small_disk(tmp_path, '2304k')
    try:
        bag = disk / 'bag'
        # 1.5 s: its bag alone would fit (about 1.5 MB), not with its report.
        rc, _, err = twolink('run', PAPER, '--duration', '1.5', '--bag', bag, '--isolated',
                             timeout=300)
        line = one_line_error(rc, err, 'the bag and report of 1.5 s', '--no-report')
        assert not list(disk.iterdir())
        fits = line.split('--duration ')[1].split(' s')[0]
        rc, out, err = twolink('run', PAPER, '--duration', fits, '--bag', bag, '--isolated',
                               timeout=300)
        assert rc == 0, err
        assert (disk / 'bag-report' / 'report.md').is_file() and 'report: ' in out
    finally:
        subprocess.run(['umount', str(disk)], check=True, timeout=30)


def test_run_whose_report_fails_exits_1_and_its_retry_is_welcome(tmp_path, runs):
    from run_support import twolink as start_twolink, wait_running
    from twolink_ros.cli.main import main
    disk = _small_disk(tmp_path, '8m')
    try:
        bag, filler = disk / 'bag', disk / 'filler'
        proc = start_twolink(['run', str(PAPER), '--duration', '1', '--bag', str(bag),
                              '--isolated'])
        runs.append(proc)
        wait_running(proc, disk / 'bag-logs')
        # Room for the rest of the bag (its estimate) and 300 KB: not for its report.
        written = sum(f.stat().st_size for f in bag.iterdir())
        room = budget.bag_bytes(1000, 2) - written + (300 << 10)
        with filler.open('wb') as f:
            f.truncate(0)
            f.write(b'\0' * max(shutil.disk_usage(disk).free - room, 0))
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 1, out + err
        lines = [x for x in err.splitlines() if 'report' in x]
        assert len(lines) == 1 and 'Traceback' not in err, err
        # The report checks its disk before it writes (the disk filled during the run).
        assert 'the report failed: the report of' in lines[0] and 'free in' in lines[0]
        assert f'twolink report {bag} --out {disk / "bag-report"}' in lines[0]
        assert (bag / 'metadata.yaml').is_file()
        assert not (disk / 'bag-report').exists()  # nothing half-written left behind
        filler.unlink()
        assert main(['report', str(bag), '--no-figures']) == 0
        assert (disk / 'bag-report' / 'report.md').is_file()
    finally:
        subprocess.run(['umount', str(disk)], check=True, timeout=30)


def test_report_that_fills_its_disk_leaves_nothing_behind(tmp_path):
    """A cut bag (its size unknown before reading) reported onto a small disk."""
    from bag_support import write_result_bag
    from test_bag_reindex import cut_short
    from test_report import short_scenario
    from twolink_ros.core.simulation import simulate
    bag = write_result_bag(simulate(short_scenario(duration=1.0)), tmp_path / 'bag')
    cut_short(bag, 0.9)
    disk = _small_disk(tmp_path, '128k')
    try:
        out = disk / 'report'
        rc, _, err = twolink('report', bag, '--out', out, '--no-figures')
        one_line_error(rc, err, f'{out}/series.csv', 'No space left on device')
        assert not out.exists()  # its retry is not refused
        subprocess.run(['mount', '-o', 'remount,size=8m', str(disk)], check=True, timeout=30)
        rc, _, err = twolink('report', bag, '--out', out, '--no-figures')
        assert rc == 0 and (out / 'report.md').is_file(), err
    finally:
        subprocess.run(['umount', str(disk)], check=True, timeout=30)


def test_report_whose_files_would_not_fit_is_refused_before_writing(tmp_path):
    from bag_support import write_result_bag
    from test_report import short_scenario
    from twolink_ros.core.simulation import simulate
    bag = write_result_bag(simulate(short_scenario(duration=1.0)), tmp_path / 'bag')
    disk = _small_disk(tmp_path, '1m')
    try:
        rc, _, err = twolink('report', bag, '--out', disk / 'report')
        one_line_error(rc, err, f'the report of {bag} (1001 steps)', 'free in', '--no-figures')
        assert not list(disk.iterdir())
    finally:
        subprocess.run(['umount', str(disk)], check=True, timeout=30)


def test_interrupted_sim_out_leaves_no_folder(tmp_path):
    out = tmp_path / 'out'
    group = ProcessGroup()
    try:
        proc = group.start([sys.executable, '-m', 'twolink_ros.cli.main', 'sim', str(PAPER),
                            '--duration', '300', '--out', str(out)], start_new_session=True,
                           preexec_fn=_limit_address_space)
        deadline = time.monotonic() + 60
        while not out.exists() and time.monotonic() < deadline:
            assert proc.poll() is None, proc.stdout.read()
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        text = proc.communicate(timeout=30)[0]
    finally:
        group.stop_all()
    assert proc.returncode == 130, text
    assert not out.exists()
