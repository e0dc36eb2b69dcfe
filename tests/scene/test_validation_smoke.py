"""The validation scripts of the calibrated disc and bar
(benchmarks/disc_calibrated.py, bar_calibrated.py) in their small
configurations: each runs end to end through the sweep, prints its table and
draws its figure (the full studies are benchmarks, not tests)."""

import json
import re
import subprocess
import sys

import pytest
from builders import REPO



def plugin_totals(rundir):
    """The plugin's own summary line of a run (log.lammps): force evaluations and
    broken bonds, counted by the relax command, not by the driver's table."""
    m = re.search(r"peri/unsat/relax: \d+ load steps, \d+ passes, \d+ minimizer iterations, "
                  r"(\d+) force evaluations .*?, (\d+) bonds broken",
                  (rundir / "log.lammps").read_text())
    assert m, f"{rundir}: no summary line"
    return int(m.group(1)), int(m.group(2))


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
    # the table's counts are the plugin's: each printed row matches the summary
    # line of one run's log (sum of the per-step rows against the relax
    # command's own totals)
    runs = sorted((tmp_path / "sw").glob("*/log.lammps"))
    assert len(runs) == 2, runs                      # one seed, two bases
    totals = {tuple(f"{v:.4g}" for v in plugin_totals(r.parent)) for r in runs}
    printed = {(rows[f"{b} 1"][0], rows[f"{b} 1"][2]) for b in ("bonded", "frictional")}
    assert printed == totals, (printed, totals)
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
    results = sorted((tmp_path / "sw").glob("*/result.json"))
    assert len(results) == 2, results                # one run per seed
    for res in results:
        h = json.loads(res.read_text())
        assert isinstance(h["crack_history"], list) and "through_spans" in h
        # the through cracks of the history are those the summary counts
        assert h["through_spans"] <= sum(c["through_Pa"] is not None for c in h["crack_history"])
    # the displacements: every point without bonds (damage 1, from the plugin's
    # compute) is isolated in the intact soil-soil bond graph of the summary
    k = lines.index("displacements at the last load step (um): largest of a point with "
                    "bonds; points without bonds / their largest")
    disp = dict(re.fullmatch(r"\s*seed (\d+): (\d+); (\d+) / (\d+)", ln).group(1, 3)
                for ln in lines[k + 1:k + 3])
    isolated = {str(json.loads(r.read_text())["seed"]): json.loads(r.read_text())
                ["final_isolated_points"] for r in results}
    assert set(disp) == {"1", "2"}
    assert all(int(disp[s]) <= isolated[s] for s in disp), (disp, isolated)
    printed = {(rows[s][0], rows[s][2]) for s in ("1", "2")}    # printed with 4 digits
    assert printed == {tuple(f"{v:.4g}" for v in plugin_totals(r.parent)) for r in results}
