"""pair_style peri/unsat frozen TYPES: bonds between two held points are never
computed.  Their extension is exactly zero, so they add nothing to a
dilatation, and their forces act on held points only: the soil moves, breaks
and ends the same, to the last bit, with or without the keyword, on 1 and 2
ranks and across a restart; the energy differs by round-off only (the
frozen bonds' deviatoric energy comes from their weighted volume)."""

import numpy as np
import pytest

from builders import assert_clean_error, bar_input, read_dump, relax_table, run_lmp

DUMP = "write_dump all custom all.dump id x y z fx fy fz c_pa[5] modify format float %.17g\n"


def frozen_bar(frozen, mode="staggered", nsteps=8, extra_after="", relax_steps=None):
    text = bar_input(nx=14, ny=3, nz=2, nsteps=nsteps, smax=60.0, g0=1.0, mode=mode,
                     relax_steps=relax_steps,
                     extra_after=extra_after + DUMP +
                     "thermo_style custom step pe\nthermo_modify format float %.17g\nrun 0\n")
    if frozen:
        text = text.replace("pair_style peri/unsat contact", "pair_style peri/unsat frozen 2 contact")
    return text


def outcome(rundir, p):
    assert p.returncode == 0, p.stdout[-3000:]
    d = read_dump(rundir / "all.dump")
    lines = p.stdout.splitlines()
    i = max(k for k, ln in enumerate(lines) if ln.split()[:2] == ["Step", "PotEng"])
    return relax_table(p.stdout), d, float(lines[i + 1].split()[1])


@pytest.mark.parametrize("mode", ["staggered", "dynamic"])
def test_frozen_container_changes_nothing_but_the_work(rundir, mode):
    runs = {}
    for frozen in (False, True):
        p = run_lmp(frozen_bar(frozen, mode), rundir, name=f"in.{frozen}")
        runs[frozen] = outcome(rundir, p)
    (t0, d0, e0), (t1, d1, e1) = runs[False], runs[True]
    assert t0[-1]["total"] > 0                                    # it cracked
    assert [r["total"] for r in t0] == [r["total"] for r in t1]
    assert [r["fevals"] for r in t0] == [r["fevals"] for r in t1]
    for c in ("x", "y", "z", "c_pa[5]"):
        np.testing.assert_array_equal(d0[c], d1[c])               # bit for bit
    assert e1 == pytest.approx(e0, rel=1e-12, abs=1e-9 * abs(e0))


@pytest.mark.mpi
def test_frozen_on_two_ranks_and_across_a_restart(rundir):
    p = run_lmp(frozen_bar(False), rundir, name="in.ref")
    ref = outcome(rundir, p)
    p = run_lmp(frozen_bar(True), rundir, nprocs=2, name="in.two")
    two = outcome(rundir, p)
    assert [r["total"] for r in ref[0]] == [r["total"] for r in two[0]]
    half = frozen_bar(True, relax_steps=4, extra_after="write_restart half.restart\n")
    assert run_lmp(half, rundir, name="in.half").returncode == 0
    rest = f"""units micro
atom_style peri
atom_modify map array
read_restart half.restart
neighbor 300.0 bin
fix bedfix bed setforce 0.0 0.0 0.0
fix dry soil suction/ramp 0.0 60.0 8
fix crack all peri/unsat/fracture pair 1 1 energy 1.0 pair 1 2 energy off stretch off
compute pa all peri/unsat/atom
peri/unsat/relax 4
{DUMP}"""
    p = run_lmp(rest, rundir, nprocs=2, name="in.rest")
    assert p.returncode == 0, p.stdout[-3000:]
    assert relax_table(p.stdout)[-1]["total"] == ref[0][-1]["total"]


def test_a_frozen_point_that_moves_is_refused(rundir):
    text = frozen_bar(True).replace("fix bedfix bed setforce 0.0 0.0 0.0\n", "")
    assert_clean_error(run_lmp(text, rundir), "of a frozen type (2) is")
    text = frozen_bar(True).replace("fix dry soil", "displace_atoms bed move 0 0 -1 units box\n"
                                    "fix dry soil")
    assert_clean_error(run_lmp(text, rundir), "frozen points must stay where they are")


def test_a_bad_frozen_type_is_refused(rundir):
    text = frozen_bar(True).replace("frozen 2", "frozen 7")
    p = run_lmp(text, rundir)
    assert p.returncode != 0 and "ERROR" in p.stdout


@pytest.mark.parametrize("nprocs", [1, pytest.param(2, marks=pytest.mark.mpi)])
def test_mode_dynamic_refuses_a_frozen_point_that_is_not_held(rundir, nprocs):
    # mode dynamic does not integrate frozen points; a force on one means no
    # fix holds it, and the run stops at the first step instead of holding it
    # silently (the same point named on every rank count)
    text = frozen_bar(True, mode="dynamic").replace("fix bedfix bed setforce 0.0 0.0 0.0\n", "")
    p = run_lmp(text, rundir, nprocs=nprocs)
    assert_clean_error(p, "fix PERI_UNSAT_DYNAMICS: atom 85 of frozen type 2 (pair_style "
                          "peri/unsat frozen) has the force")
    assert "frozen points must be held (fix setforce 0.0 0.0 0.0 on their group)" in p.stdout
