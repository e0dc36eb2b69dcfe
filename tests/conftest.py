import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from pydriver import plugin_path  # noqa: E402


@pytest.fixture(scope="session", autouse=True)
def built_plugin():
    """The suite runs against the built plugin; fail loudly if it is missing."""
    return plugin_path()


@pytest.fixture
def rundir(tmp_path):
    return tmp_path
