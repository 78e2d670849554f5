"""
pep257 docstring checks with the ament convention, as `ros2 pkg create` sets them up.

The test body is the Jazzy ament_python template. Two changes: the linter is imported
inside the test, so a missing pydocstyle fails this test instead of aborting the whole
pytest collection, and the test runs from the package root, which ``'.'`` lints.
"""

from pathlib import Path

import pytest


@pytest.fixture(autouse=True)
def _package_root(monkeypatch):
    """Run from the package root, whatever pytest's working directory."""
    monkeypatch.chdir(Path(__file__).resolve().parents[1])


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    from ament_pep257.main import main
    rc = main(argv=['.', 'test'])
    assert rc == 0, 'Found code style errors / warnings'
