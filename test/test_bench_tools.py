"""
The benches' before/after runs really run the old code.

``bench_graph.Variant(src=...)`` and ``bench_controller_tick.py --versus REV`` start a
node from a ``git archive`` export of an old revision. The bench script itself imports
the package from the tree, so the node used to be loaded from the tree too: both sides
of a before/after were the new code.
"""

from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'bench'))
from bench_pingpong import export_revision  # noqa: E402, I100

WHICH = ('import sys; sys.path.insert(0, "bench"); import bench_graph; '
         'entry, main = bench_graph.load_entry("controller", sys.argv[1] or None); '
         'print(sys.modules[main.__module__].__file__)')


def loaded_from(src: str) -> str:
    return subprocess.run([sys.executable, '-c', WHICH, src], cwd=ROOT, check=True,
                          capture_output=True, text=True, timeout=60).stdout.strip()


def test_a_node_of_an_exported_revision_runs_from_the_export(tmp_path):
    src = export_revision('HEAD', tmp_path)
    assert loaded_from(src).startswith(src + '/twolink_ros/')
    assert loaded_from('').startswith(str(ROOT / 'twolink_ros') + '/')
