"""
flake8 with the ament configuration over the package, as `ros2 pkg create` sets it up.

The test body is the Jazzy ament_python template. Two changes: the linter is imported
inside the test, so a missing flake8 fails this test instead of aborting the whole
pytest collection, and the test runs from the package root, which ``argv=[]`` lints.
"""

from pathlib import Path

import pytest


@pytest.fixture(autouse=True)
def _package_root(monkeypatch):
    """Run from the package root, whatever pytest's working directory."""
    monkeypatch.chdir(Path(__file__).resolve().parents[1])


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    from ament_flake8.main import main_with_errors
    rc, errors = main_with_errors(argv=[])
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + \
        '\n'.join(errors)
