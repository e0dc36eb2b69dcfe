"""Plugin side: every command and fix checks its prerequisites and
stops with a LAMMPS error (no segfault), refuses edits of its internal state,
never breaks a bond at an unconverged state, bounds its work, and keeps the
load across a restart."""

import sys
import time

import numpy as np
import pytest

from builders import (REPO, CRASH, MICRO_LATTICE, assert_clean_error, block, irregular_cloud,
                      placed_points, read_dump, relax_table, run_lmp, write_data)


# --- prerequisites: a clear error, never a segfault ------------------------------

@pytest.mark.parametrize("pair", ["pair_style zero 3000.0\npair_coeff * *",
                                  "pair_style peri/unsat\npair_coeff 1 1 4.9e4 1.88e4 3015.0"])
def test_relax_needs_atom_style_peri(rundir, pair):
    """Another pair style, or peri/unsat itself, on atom_style atomic (was a segfault)."""
    text = MICRO_LATTICE.replace("atom_style peri", "atom_style atomic") + f"""
region box block -0.5 3.5 -0.5 3.5 -0.5 3.5
create_box 1 box
create_atoms 1 box
mass 1 1.0
{pair}
peri/unsat/relax 2
"""
    assert_clean_error(run_lmp(text, rundir), "requires atom_style peri")


def test_relax_needs_pair_coeff(rundir):
    assert_clean_error(run_lmp(block(coeff="", fracture="pair 1 1 stretch 1e-3"), rundir),
                       "has no pair_coeff")


# --- the internal bond fix is not the user's ---------------------------------------

@pytest.mark.parametrize("fid,what", [("PERI_UNSAT_BONDS", "bond"),
                                      ("PERI_UNSAT_SUCTION", "suction")])
def test_user_fix_with_the_internal_id_is_refused(rundir, fid, what):
    """Defined before the pair's coefficients (the suction fix exists from the
    first pair_coeff on; a later fix of that ID is LAMMPS' own replacement error)."""
    text = block(relax="run 0").replace("pair_style peri/unsat\n",
                                        f"fix {fid} all nve\npair_style peri/unsat\n")
    assert_clean_error(run_lmp(text, rundir),
                       f"fix ID {fid} is reserved for the pair's internal {what} fix")


@pytest.mark.parametrize("style", ["PERI_UNSAT_BONDS", "PERI_UNSAT_SUCTION"])
def test_user_defined_internal_style_is_refused(rundir, style):
    text = block(extra_before=f"fix mine all {style}", relax="run 0")
    assert_clean_error(run_lmp(text, rundir), "internal to pair_style peri/unsat")


def test_unfix_of_the_bond_fix_is_refused(rundir):
    """Today broken bonds would heal silently: the next run must stop instead."""
    text = block(smax=4e4, relax="peri/unsat/relax 2", extra_after="unfix PERI_UNSAT_BONDS\nrun 0")
    assert_clean_error(run_lmp(text, rundir), "was deleted (unfix)")


def test_delete_atoms_after_families_is_refused(rundir):
    text = block(relax="run 0", extra_after="region cut block 3.5 5.5 -1 4 -1 3\n"
                 "delete_atoms region cut\nrun 0")
    assert_clean_error(run_lmp(text, rundir), "bond families were built with 72")


def test_tiny_volume_point_is_refused_by_name(rundir):
    X, V = irregular_cloud(n_side=5, spacing=1e3, jitter=0.2, seed=3)
    V[17] *= 1e-6
    write_data(rundir / "points.data", X, V, margin=2e3)
    text = """units micro
boundary m m m
atom_style peri
atom_modify map array
read_data points.data
pair_style peri/unsat
pair_coeff * * 4.9e4 1.88e4 2600.0
run 0
"""
    p = run_lmp(text, rundir)
    assert_clean_error(p, "atom 18 has volume")


@pytest.mark.parametrize("ratio", [2e-3, 1e3])
def test_small_and_large_volume_points_move_with_their_neighbours(rundir, ratio):
    """Free shrinkage with one point 2e-3 (twice the refusal threshold) or 1e3
    times the mean volume: every
    point, that one included, contracts by eps = -S_r s/(3K) (closed form)."""
    X, V = irregular_cloud(n_side=6, spacing=1e3, jitter=0.3, seed=21)
    k = len(X) // 2 + 3
    V[k] *= ratio
    write_data(rundir / "points.data", X, V, margin=2e3)
    s, K = 20.0, 4.9e4
    text = f"""units micro
boundary m m m
atom_style peri
atom_modify map array
read_data points.data
pair_style peri/unsat
pair_coeff * * {K} 1.88e4 2600.0 20.0 2.0 0.0 1.0
fix dry all suction/ramp {s} {s} 1
peri/unsat/relax 1
write_dump all custom out.dump id x y z modify format float %.17g
"""
    p = run_lmp(text, rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    assert relax_table(p.stdout)[0]["converged"]
    d = read_dump(rundir / "out.dump")
    Y = np.c_[d["x"], d["y"], d["z"]]
    eps = -(1 / np.sqrt(2)) * s / (3 * K)          # S_r(sa) = 2^-1/2 for n = 2
    u = (Y - Y.mean(0)) - (X - X.mean(0))
    R = np.linalg.norm(X - X.mean(0), axis=1).max()
    err = np.linalg.norm(u - eps * (X - X.mean(0)), axis=1) / (abs(eps) * R)
    assert err[k] < 1e-3 and err.max() < 1e-3, (err[k], err.max())


# --- never break at an unconverged state; bounded work ------------------------------

def test_unconverged_step_breaks_nothing_and_stops(rundir):
    """maxiter 2 cannot reach equilibrium: the step is flagged with its reason,
    no bond breaks there (a stretch criterion of 1e-9 would break every bond
    of a converged state) and the remaining steps are not run."""
    relax = "peri/unsat/relax 4 maxiter 2"
    text = block(smax=4e4, fracture="pair 1 1 stretch 1e-9", relax=relax,
                 extra_before="fix hold all setforce 0.0 0.0 NULL\nregion b block -1 6 -1 4 -1 0.5\n"
                 "group base region b\nfix pin base setforce 0.0 0.0 0.0")
    p = run_lmp(text.replace("fix hold all setforce 0.0 0.0 NULL\n", ""), rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    rows = relax_table(p.stdout)
    assert len(rows) == 1 and not rows[0]["converged"] and rows[0]["reason"] == "maxiter"
    assert rows[0]["broken"] == 0 and rows[0]["total"] == 0
    assert "remaining 3 load steps are not run" in p.stdout
    assert "stopped at load step 1: not converged" in p.stdout

    p = run_lmp(text.replace("fix hold all setforce 0.0 0.0 NULL\n", "")
                .replace(relax, relax + " unconverged continue"), rundir, name="in.cont")
    rows = relax_table(p.stdout)
    assert p.returncode == 0 and len(rows) == 4
    assert all(not r["converged"] and r["total"] == 0 for r in rows)

    # control: converged, the same criterion breaks bonds
    p = run_lmp(text.replace("fix hold all setforce 0.0 0.0 NULL\n", "")
                .replace(relax, "peri/unsat/relax 1 mode single"), rundir, name="in.ok")
    rows = relax_table(p.stdout)
    assert rows[0]["converged"] and rows[0]["total"] > 0


def test_soft_material_is_bounded_and_flagged(rundir):
    """E = 1 kPa under 100 kPa suction (shrinkage strain ~10): the load step
    stops at its caps within seconds, says why and breaks nothing there."""
    t0 = time.time()
    text = block(coeff="0.98 0.376", smax=100.0, nsteps=3, fracture="pair 1 1 stretch 1e-3",
                 relax="peri/unsat/relax 3 maxiter 300",
                 extra_before="region b block -1 6 -1 4 -1 0.5\ngroup base region b\n"
                 "fix pin base setforce 0.0 0.0 0.0")
    p = run_lmp(text, rundir, timeout=300)
    assert time.time() - t0 < 120
    assert p.returncode == 0, p.stdout[-2000:]
    rows = relax_table(p.stdout)
    assert rows and not rows[-1]["converged"] and rows[-1]["broken"] == 0
    assert "did not reach equilibrium" in p.stdout
    for crash in CRASH:
        assert crash not in p.stdout


def test_budget_caps_a_load_step(rundir):
    p = run_lmp(block(smax=4e4, relax="peri/unsat/relax 2 budget 5"), rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    rows = relax_table(p.stdout)
    # LAMMPS checks maxeval between iterations: one line search may overrun it
    assert rows[0]["fevals"] < 100 and not rows[0]["converged"]
    assert rows[0]["reason"] == "budget" and len(rows) == 1


# --- restart keeps the load -----------------------------------------------------------

def restart_pair(rundir, second_ramp):
    first = block(smax=50.0, nsteps=10, relax="peri/unsat/relax 5",
                  fracture="pair 1 1 stretch 1.0") + "write_restart half.restart\n"
    p = run_lmp(first, rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    second = f"""read_restart half.restart
{second_ramp}
fix crack all peri/unsat/fracture pair 1 1 stretch 1.0
peri/unsat/relax 1
"""
    return run_lmp(second, rundir, name="in.second")


def test_restart_with_the_same_ramp_continues(rundir):
    p = restart_pair(rundir, "fix dry all suction/ramp 0.0 50.0 10")
    assert p.returncode == 0, p.stdout[-2000:]
    rows = relax_table(p.stdout)
    assert rows[0]["step"] == 6 and rows[0]["suction"] == pytest.approx(30.0)


@pytest.mark.parametrize("ramp", ["fix other all suction/ramp 0.0 50.0 10",
                                  "fix dry all suction/ramp 0.0 50.0 100"])
def test_restart_with_another_ramp_is_refused(rundir, ramp):
    """Another fix ID or another N would drop the load from 25 kPa to 5 or 2.75."""
    assert_clean_error(restart_pair(rundir, ramp), "the restart file holds suction 25")


# --- warm starts -----------------------------------------------------------

def warm_block(warm, extra_between=""):
    return block(smax=100.0, nsteps=6, fracture="pair 1 1 stretch 1.0",
                 relax=f"peri/unsat/relax 3 warm {warm}\n{extra_between}peri/unsat/relax 3 warm {warm}",
                 extra_before="region b block -1 6 -1 4 -1 0.5\ngroup base region b\n"
                 "fix pin base setforce 0.0 0.0 0.0",
                 extra_after="write_dump all custom out.dump id x y z modify format float %.17g")


def test_warm_start_reaches_the_cold_equilibrium_with_fewer_evaluations(rundir):
    """Restrained block, no breaking: the extrapolated start converges to the
    same equilibrium as the cold start (to the tolerance) in fewer evaluations."""
    res = {}
    for w in ("no", "yes"):
        p = run_lmp(warm_block(w), rundir, name=f"in.{w}")
        assert p.returncode == 0, p.stdout[-2000:]
        rows = relax_table(p.stdout)
        assert len(rows) == 6 and all(r["converged"] for r in rows)
        d = read_dump(rundir / "out.dump")
        res[w] = (np.c_[d["x"], d["y"], d["z"]], rows, p.stdout)
    (xc, rc, _), (xw, rw, out) = res["no"], res["yes"]
    X0 = np.round(xc / 1000.0) * 1000.0
    umax = np.abs(xc - X0).max()
    assert np.abs(xw - xc).max() < 1e-3 * umax, (np.abs(xw - xc).max(), umax)
    # steps 2.. are warm-started: fewer force evaluations than cold
    assert sum(r["fevals"] for r in rw[1:]) < 0.7 * sum(r["fevals"] for r in rc[1:])
    assert "2 warm starts" in out and "3 warm starts" in out   # the history carries over


def test_warm_history_crosses_a_restart(rundir):
    """The restrained block's 6 load steps, stopped after 3 with a restart and
    continued in a new LAMMPS: the continuation warm-starts its first load step
    from the restart file's history, so its rows are those of the uninterrupted
    run, force evaluations included (no restart data is left unused)."""
    p = run_lmp(warm_block("yes"), rundir, name="in.whole")
    assert p.returncode == 0, p.stdout[-2000:]
    whole = relax_table(p.stdout)
    half = warm_block("yes").replace("peri/unsat/relax 3 warm yes\nperi/unsat/relax 3 warm yes",
                                     "peri/unsat/relax 3 warm yes\nwrite_restart half.restart")
    assert "write_restart half.restart" in half
    p = run_lmp(half, rundir, name="in.half")
    assert p.returncode == 0, p.stdout[-2000:]
    rest = """read_restart half.restart
region b block -1 6 -1 4 -1 0.5
group base region b
fix pin base setforce 0.0 0.0 0.0
fix dry all suction/ramp 0.0 100.0 6
fix crack all peri/unsat/fracture pair 1 1 stretch 1.0
peri/unsat/relax 3 warm yes
"""
    p = run_lmp(rest, rundir, name="in.rest")
    assert p.returncode == 0, p.stdout[-2000:]
    assert "Unused restart file" not in p.stdout, p.stdout[:3000]
    assert ", 3 warm starts" in p.stdout
    cont = relax_table(p.stdout)
    keys = ("step", "passes", "total", "fevals", "fnorm")
    assert [[r[k] for k in keys] for r in cont] == [[r[k] for k in keys] for r in whole[3:]]


def test_warm_history_is_dropped_when_atoms_were_moved(rundir):
    p = run_lmp(warm_block("yes", extra_between="displace_atoms all move 1.0 0 0 units box\n"),
                rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    assert p.stdout.count(", 2 warm starts") == 2           # the second command starts cold


# --- neighbourhood selection of the bonds to break ---------------------------

def line_of_points(select):
    """12 points on a line, 1 mm apart (ids 1..12), nearest-neighbour bonds
    only, then held at prescribed stretches: bonds 3-4 (2.0 s_c) and 4-5
    (1.5 s_c) are close, bond 10-11 (1.8 s_c) is far from both."""
    sc = 1e-3
    stretch = {3: 2.0, 4: 1.5, 10: 1.8}          # bond (id, id + 1)
    x = [0.0]
    for k in range(1, 12):
        x.append(x[-1] + 1000.0 * (1 + stretch.get(k, 0.0) * sc))
    moves = "\n".join(f"set atom {k + 1} x {xk!r}" for k, xk in enumerate(x))
    return placed_points([1000.0 * k for k in range(12)], [1] * 12, 1, 15000) + f"""pair_style peri/unsat
pair_coeff 1 1 4.9e4 1.88e4 1200.0
fix hold all setforce 0.0 0.0 0.0
fix crack all peri/unsat/fracture select {select} pair 1 1 stretch {sc}
run 0 post no
{moves}
peri/unsat/relax 0
"""


@pytest.mark.parametrize("select,passes", [("global", 4), ("local", 3)])
def test_local_selection_breaks_far_apart_bonds_in_one_pass(rundir, select, passes):
    """Hand count.  Global band: one bond per pass (2-3, 9-10, 3-4), then a pass
    that breaks none: 4 passes.  Local: the first pass breaks 2-3 and the far
    9-10 together but not 3-4 (its neighbourhood holds 2-3), the second 3-4:
    3 passes."""
    p = run_lmp(line_of_points(select), rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    row = relax_table(p.stdout)[0]
    assert row["total"] == 3 and row["passes"] == passes, row


def test_load_stepping_benchmark_smoke():
    """The benchmark's small configuration (4 load steps to 12 kPa, the
    reference, warm starts, warm starts with looser passes): every variant
    breaks bonds, the same ones (the staggered modes end every load step at an
    equilibrium, however they get there), and the warm starts cost fewer force
    evaluations than the reference (measured: 601, 495, 431)."""
    sys.path.insert(0, str(REPO / "benchmarks"))
    import bench_load_stepping
    rows = bench_load_stepping.main(["--smoke"])
    assert [r[0] for r in rows] == ["reference", "warm", "warm, ftol/pass 1e-5"]
    ref = rows[0]
    assert ref[4] > 0, "nothing broke: the smoke lost its teeth"
    for label, _steps, fevals, _passes, broken, _wall, damage in rows[1:]:
        assert broken == ref[4], label
        assert np.array_equal(damage, ref[6]), label
        assert fevals < ref[2], (label, fevals, ref[2])


def test_loose_passes_end_at_the_users_tolerance(rundir):
    """ftol/pass 1e-3 relaxes between break passes to a 1000x looser tolerance,
    but every load step ends at ftol: the table's force (of the last
    relaxation) is below ftol x Vbar^(2/3) x S_r s = S_r s here (V = 1e9)."""
    text = block(smax=300.0, nsteps=3, fracture="pair 1 1 stretch 5e-5",
                 relax="peri/unsat/relax 3 ftol/pass 1e-3",
                 extra_before="region b block -1 6 -1 4 -1 0.5\ngroup base region b\n"
                 "fix pin base setforce 0.0 0.0 0.0")
    p = run_lmp(text, rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    rows = relax_table(p.stdout)
    assert rows[-1]["total"] > 0 and any(r["passes"] > 2 for r in rows)
    for r in rows:
        assert r["converged"] and r["fnorm"] <= r["sigma"] * (1 + 1e-9), r
    p = run_lmp(text.replace("ftol/pass 1e-3", "ftol/pass 1e-7"), rundir, name="in.bad")
    assert_clean_error(p, "ftol/pass 1e-07 must be >= ftol 1e-06")


# --- adaptive load steps ---------------------------------------------------

def held_chain(adapt):
    """Three held points (y = X), bonds 1-2 (type pair 1-1, s_c = 1e-4) and
    2-3 (1-2, s_c = 1.5e-4).  Held, a bond's mechanical stretch is S_r s / (3K)
    (hand value), so bond 1-2 must break at S_r s = 3K 1e-4 = 14.7 kPa and 2-3 at
    22.05 kPa, above sa = 20 kPa: with n = 1.5 the suction stress keeps rising
    with s (as s^(2-n)), so both loads are reached."""
    return placed_points([0.0, 1000.0, 2000.0], [1, 1, 2], 2, 4000) + f"""pair_style peri/unsat
pair_coeff 1 1 4.9e4 1.88e4 1200.0 20.0 1.5 0.0 1.0
pair_coeff 2 2 4.9e4 1.88e4 1200.0 20.0 1.5 0.0 1.0
pair_coeff 1 2 1200.0
fix hold all setforce 0.0 0.0 0.0
fix dry all suction/ramp 0.0 2000.0 1
fix crack all peri/unsat/fracture pair 1 1 stretch 1e-4 pair 1 2 stretch 1.5e-4 pair 2 2 energy off stretch off
peri/unsat/relax 1 {adapt}
"""


def test_adaptive_steps_find_each_threshold_load(rundir):
    """One load step 0 -> 2 MPa: without sub-steps both bonds break at
    S_r s = 60 kPa; with 'adapt 0.01 levels 30' each breaks in its own sub-step
    at a suction stress within 1 % above its threshold 3K s_c."""
    thr = {1: 3 * 4.9e4 * 1e-4, 2: 3 * 4.9e4 * 1.5e-4}              # kPa
    p = run_lmp(held_chain(""), rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    row = relax_table(p.stdout)[0]
    assert row["broken"] == 2 and row["sub"] == 1 and row["sigma"] > 3 * thr[2]
    p = run_lmp(held_chain("adapt 0.01 levels 30"), rundir, name="in.adapt")
    assert p.returncode == 0, p.stdout[-2000:]
    row = relax_table(p.stdout)[0]
    assert row["broken"] == 2 and row["total"] == 2 and row["converged"]
    subs = [ln.split() for ln in p.stdout.splitlines() if " sub-step " in ln]
    breaks = [float(w[-4].rstrip(",")) for w in subs if int(w[-4 + 1]) > 0]
    assert len(breaks) == 2, subs
    for k, sig in zip((1, 2), breaks):
        assert thr[k] <= sig <= 1.01 * thr[k] * (1 + 1e-9), (k, sig, thr[k])
    assert row["sub"] == len(subs) >= 3


def test_relax_table_is_printed_as_its_reader_declares_it(rundir):
    """The command prints its table from one column declaration; the driver's
    reader (pydriver.relax_table.TABLE) must name the same columns in the same
    order, or it finds no rows at all."""
    from pydriver import relax_table as rt
    p = run_lmp(block(), rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    headers = [ln.split() for ln in p.stdout.splitlines() if "fevals" in ln.split()]
    assert headers == [rt.HEADER]
    rows = rt.read(p.stdout)
    assert [r["step"] for r in rows] == [1, 2, 3, 4]
    assert all(isinstance(r[c], int) for r in rows for c in rt.INT_COLUMNS)
    assert rows[-1]["suction"] == pytest.approx(100.0)
