"""fix suction/ramp: load-step counting, thermo outputs against the closed-form
van Genuchten curve, per-atom suction in dumps; and the shipped smoke input."""

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from lmp_helpers import irregular_cloud, peri_head, read_dump, run_lmp, write_data
from refmodel import van_genuchten

REPO = Path(__file__).resolve().parents[1]

HEAD = peri_head("4.9e7 1.88e7 2.6e-3 {vg}")


@pytest.fixture
def cloud_dir(rundir):
    X, V = irregular_cloud(n_side=4, seed=1)
    write_data(rundir / "points.data", X, V)
    return rundir


def thermo_rows(text, ncol):
    pat = r"^\s+0" + r"\s+(\S+)" * ncol + r"\s*$"
    return [[float(v) for v in row] for row in re.findall(pat, text, re.M)]


def test_default_counting_and_outputs(cloud_dir):
    vg = "15e3 1.6 0.1 0.95"
    text = (HEAD.format(vg=vg) +
            "fix ramp all suction/ramp 10e3 250e3 4\n"
            "thermo_style custom step f_ramp[1] f_ramp[2] f_ramp[3] f_ramp[4]\n"
            "thermo_modify format float %.15g\n" + "run 0\n" * 6)
    p = run_lmp(text, cloud_dir)
    assert p.returncode == 0, p.stdout[-2000:]
    rows = thermo_rows(p.stdout, 4)
    ks = [r[0] for r in rows]
    assert ks == [0, 1, 2, 3, 4, 4]                  # capped at N
    for k, s, sr, sig in rows:
        s_expect = 10e3 + (250e3 - 10e3) * k / 4
        assert s == pytest.approx(s_expect, rel=1e-14)
        sr_expect = van_genuchten(s_expect, 15e3, 1.6, 0.1, 0.95)
        assert sr == pytest.approx(sr_expect, rel=1e-12)
        assert sig == pytest.approx(sr_expect * s_expect, rel=1e-12)


def test_variable_driven_loop_and_dump(cloud_dir):
    text = (HEAD.format(vg="") +
            "fix ramp all suction/ramp 0 250e3 250 step v_k\n"
            "compute pa all peri/unsat/atom\n"
            "thermo_style custom step f_ramp[1] f_ramp[2]\n"
            "variable k loop 3\nlabel step\nrun 0\n"
            "write_dump all custom s${k}.dump id f_PERI_UNSAT_SUCTION c_pa[1] c_pa[2] c_pa[3]\n"
            "next k\njump SELF step\n")
    p = run_lmp(text, cloud_dir)
    assert p.returncode == 0, p.stdout[-2000:]
    assert [r[0] for r in thermo_rows(p.stdout, 2)] == [1, 2, 3]
    d = read_dump(cloud_dir / "s3.dump")
    assert np.allclose(d["f_PERI_UNSAT_SUCTION"], 3e3)
    assert np.allclose(d["c_pa[1]"], 3e3)
    assert np.allclose(d["c_pa[2]"], van_genuchten(3e3))
    assert np.allclose(d["c_pa[3]"], 3e3 * van_genuchten(3e3))


def test_group_only(cloud_dir):
    text = (HEAD.format(vg="") + "region half block INF 1.5e-3 INF INF INF INF units box\n"
            "group half region half\nfix ramp half suction/ramp 50e3 50e3 1\n"
            "compute pa all peri/unsat/atom\nrun 0\n"
            "write_dump all custom g.dump id x c_pa[1]\n")
    p = run_lmp(text, cloud_dir)
    assert p.returncode == 0, p.stdout[-2000:]
    d = read_dump(cloud_dir / "g.dump")
    inside = d["x"] <= 1.5e-3
    assert inside.any() and (~inside).any()
    assert np.all(d["c_pa[1]"][inside] == 50e3) and np.all(d["c_pa[1]"][~inside] == 0.0)


def test_smoke_input_autoloads_plugin(rundir):
    """`lmp -in inputs/smoke.in` with no plugin command: the entry point loads it."""
    src = REPO / "inputs" / "smoke.in"
    assert "plugin" not in src.read_text()
    shutil.copy(src, rundir / "smoke.in")
    p = run_lmp(src.read_text(), rundir, name="smoke.in")
    assert p.returncode == 0, p.stdout[-2000:]
    assert "Loaded 1 plugins" in p.stdout
    assert p.stdout.count("Stopping criterion = force tolerance") == 5   # k = 1..5
    # last thermo line of each load step: step k s S_r S_r*s strain expected press fnorm
    rows = re.findall(r"^\s+\d+\s+(\d)\s+(\S+)\s+\S+\s+\S+\s+(\S+)\s+(\S+)\s+\S+\s+\S+\s*\n"
                      r"Loop time", p.stdout, re.M)
    assert [int(r[0]) for r in rows] == [0, 1, 2, 3, 4, 5]
    for k, s, strain, expect in rows[1:]:
        assert float(s) == pytest.approx(50.0 * int(k))
        assert float(strain) == pytest.approx(float(expect), rel=1e-6)
    # the shipped reference log (inputs/smoke.log.ref, the input's expected
    # output): the same converged rows (load step, suction, S_r, S_r s, strain),
    # S_r also against the closed form (sa = 20 kPa, n = 2)
    def converged_rows(text):
        out = {}
        for ln in text.splitlines():
            v = ln.split()
            if len(v) == 9 and v[0].isdigit() and v[1].isdigit() and int(v[1]) > 0:
                out[int(v[1])] = [float(x) for x in v[2:6]]   # last row of a step wins
        return out
    got = converged_rows(p.stdout)
    ref = converged_rows((REPO / "inputs" / "smoke.log.ref").read_text())
    assert sorted(got) == sorted(ref) == [1, 2, 3, 4, 5]
    for k in ref:
        s = 50.0 * k
        assert ref[k][1] == pytest.approx((1 + (s / 20.0) ** 2) ** -0.5, rel=1e-7)
        assert got[k] == pytest.approx(ref[k], rel=1e-6), k
