import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

# Tests that drive LAMMPS reach the plugin through pydriver.lammps_env /
# open_lammps, which raise FileNotFoundError naming the missing plugin and
# `make build`; the pure-Python tests (scene, geometry, metrics) run without it:
#   PERI_UNSAT_PLUGIN_DIR=/nonexistent pytest tests/test_driver.py -k "rule or metrics"


@pytest.fixture
def rundir(tmp_path):
    return tmp_path
