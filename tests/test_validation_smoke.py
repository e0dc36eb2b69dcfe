"""The validation scripts of the calibrated disc and bar
(benchmarks/disc_calibrated.py, bar_calibrated.py) in their small
configurations: each runs end to end through the sweep, prints its table and
draws its figure (the full studies are benchmarks, not tests)."""

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def run_smoke(script, tmp_path, seeds, fig):
    """benchmarks/SCRIPT --smoke into tmp_path/sw, two jobs; returns its stdout."""
    p = subprocess.run([sys.executable, str(REPO / "benchmarks" / script), "--smoke", "-o",
                        str(tmp_path / "sw"), "--seeds", seeds, "-j", "2", "--figure", str(fig)],
                       capture_output=True, text=True, timeout=1200)
    assert p.returncode == 0, p.stderr[-3000:]
    return p


@pytest.mark.slow
def test_calibrated_disc_script_smoke(tmp_path):
    fig = tmp_path / "f.png"
    p = run_smoke("disc_calibrated.py", tmp_path, "1", fig)
    lines = p.stdout.splitlines()
    head = lines[0].split()
    assert head[:4] == ["base", "seed", "fevals", "wall"]
    rows = {ln.split()[0] + " " + ln.split()[1]: ln.split()[2:] for ln in lines[1:-1]}
    for base in ("bonded", "frictional"):
        assert f"{base} 1" in rows and f"{base} mean" in rows and f"{base} sprd" in rows
        vals = [float(v) for v in rows[f"{base} 1"]]
        assert vals[0] > 0 and vals[2] > 0            # force evaluations, broken bonds
        assert all(float(v) == 0 for v in rows[f"{base} sprd"] if v != "nan")   # one seed
    assert fig.exists() and fig.stat().st_size > 10_000


@pytest.mark.slow
def test_bar_validation_script_smoke(tmp_path):
    """benchmarks/bar_calibrated.py on its small bar (60 mm, two ridges, 40
    steps): the table has its columns, a row per seed, the mean and spread
    rows, the figure is drawn, and the crack history of the runs is in their
    result.json."""
    fig = tmp_path / "h.png"
    p = run_smoke("bar_calibrated.py", tmp_path, "1,2", fig)
    lines = p.stdout.splitlines()
    assert lines[0].split()[:4] == ["seed", "fevals", "wall", "s"]
    end = lines.index("")                       # the table, then the crack openings
    rows = {ln.split()[0]: ln.split()[1:] for ln in lines[1:end]}
    assert lines[end + 1].startswith("openings of the through cracks")
    assert [ln.split(":")[0].strip() for ln in lines[end + 2:end + 4]] == ["seed 1", "seed 2"]
    assert set(rows) == {"1", "2", "mean", "sprd"}
    assert all(float(rows[s][0]) > 0 and float(rows[s][2]) > 0 for s in ("1", "2"))
    assert fig.exists() and fig.stat().st_size > 10_000
    import json
    for res in (tmp_path / "sw").glob("*/result.json"):
        h = json.loads(res.read_text())
        assert isinstance(h["crack_history"], list) and "through_spans" in h
