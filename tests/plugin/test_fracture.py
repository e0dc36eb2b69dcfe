"""Bond work and breaking (fix peri/unsat/fracture) and quasi-static
load stepping (command peri/unsat/relax), checked against hand-computed values.

Hand values used below (inverse influence omega = 1/r0, no partial volumes):
two points of volume V at distance r0 have m = omega r0^2 V = r0 V and
dilatation theta = 3 e / r0, so the bond force density is
  T = t_12 + t_21 = 18 K e_m / (r0^2 V),   e_m = e + r0 S_r s / (3 K),
and the work of a linear loading path is w = T e_m / 2 = 9 K e_m^2 / (r0^2 V).
"""

import math

import numpy as np
import pytest

from builders import (PeriSystem, bar_input, crack_set, irregular_cloud, notched_bar_continuation,
                      notched_bar_input, ranks_and_restart_agree, read_dump, relax_table, run_lmp,
                      write_data)
from refmodel import van_genuchten

K, G = 4.9e4, 1.88e4          # kPa (units micro)
R0, V = 1000.0, 1.0e9         # um, um^3
DELTA2 = 1500.0               # horizon of the two-point tests


def wcrit(g0, delta):
    return 4.0 * g0 / (math.pi * delta**4)


def two_points(fracture, extra=()):
    ps = PeriSystem([[0, 0, 0], [R0, 0, 0]], [V, V], coeffs=(f"* * {K} {G} {DELTA2}",),
                    units="micro", margin=3000.0)
    ps.command(*extra, f"fix crack all peri/unsat/fracture {fracture}")
    return ps


def crack_vector(ps, k):
    return ps.lmp.extract_fix("crack", 0, 1, k)


def test_single_bond_work_and_energy_criterion():
    """Prescribed stretches: w matches 9 K e^2/(r0^2 V) and the bond breaks at
    the first state with w >= w_c, not one step earlier."""
    g0 = 1.0e4
    wc = wcrit(g0, DELTA2)
    ec = R0 * math.sqrt(V * wc / (9.0 * K))        # extension where w = w_c
    ps = two_points(f"pair 1 1 energy {g0}", ["fix hold all setforce 0 0 0"])
    fractions = [0.2, 0.5, 0.8, 0.95, 0.99, 1.01]
    for f in fractions:
        e = f * ec
        ps.set_positions([[0, 0, 0], [R0 + e, 0, 0]])
        ps.command("peri/unsat/relax 0 mode single")
        broken = crack_vector(ps, 0)
        if f < 1.0:
            assert broken == 0, f"broke early at e = {f} e_c"
            w_hand = 9.0 * K * e * e / (R0 * R0 * V)
            assert crack_vector(ps, 3) == pytest.approx(w_hand / wc, rel=1e-9)
        else:
            assert broken == 1, "bond did not break past w_c"
    ps.close()


def test_single_bond_work_under_suction_is_mechanical():
    """A clamped bond (e = 0) under suction still stores work: e_m = r0 S_r s/(3K),
    w = 9 K e_m^2/(r0^2 V) (the restrained-shrinkage tension that cracks soil)."""
    ps = two_points("pair 1 1 energy 1.0e30", ["fix hold all setforce 0 0 0"])
    wc = wcrit(1.0e30, DELTA2)
    ps.command("run 0")     # creates the bond store that holds the suction
    for s in (5.0, 20.0, 80.0):
        ps.set_suction(s)   # set by hand; the next minimize keeps it (no ramp)
        ps.command("peri/unsat/relax 0 mode single")
        sig = van_genuchten(s, 20.0, 2.0, 0.0, 1.0) * s
        em = R0 * sig / (3.0 * K)
        assert crack_vector(ps, 3) == pytest.approx(9.0 * K * em * em / (R0 * R0 * V) / wc,
                                                    rel=1e-9)
    ps.close()


def test_single_bond_critical_stretch():
    sc = 1.0e-3
    ps = two_points(f"pair 1 1 stretch {sc}", ["fix hold all setforce 0 0 0"])
    for s, expect in ((0.5e-3, 0), (0.999e-3, 0), (1.001e-3, 1)):
        ps.set_positions([[0, 0, 0], [R0 * (1 + s), 0, 0]])
        ps.command("peri/unsat/relax 0 mode single")
        assert crack_vector(ps, 0) == expect, f"stretch {s}"
    ps.close()


def test_compressed_bond_never_breaks():
    ps = two_points("pair 1 1 energy 1.0 stretch 1e-6", ["fix hold all setforce 0 0 0"])
    ps.set_positions([[0, 0, 0], [0.9 * R0, 0, 0]])
    ps.command("peri/unsat/relax 0 mode single")
    assert crack_vector(ps, 0) == 0
    ps.close()


def pulled_bond_input(pair_lines, fracture, fx, dmax):
    """Atom 1 fixed, atom 2 pulled by a constant force fx along +x."""
    return f"""units micro
boundary m m m
atom_style peri
atom_modify map array
region box block -3000 4000 -3000 3000 -3000 3000 units box
create_box 1 box
create_atoms 1 single 0 0 0 units box
create_atoms 1 single {R0} 0 0 units box
set group all volume {V}
set group all density 1.8
{pair_lines}
group left id 1
group right id 2
fix hold left setforce 0 0 0
fix pull right addforce {fx} 0 0
fix_modify pull energy yes
{fracture}
thermo_style custom step pe fnorm
peri/unsat/relax 0 dmax {dmax} ftol 1e-2
write_dump all custom out.dump id x y z
"""


def test_no_breaking_inside_line_search():
    """Equilibrium stretch 0.9 s_c reached with trial steps of dmax = 5 e*: a
    watcher (fix external, called at every force evaluation of the minimizer)
    sees trial states far past s_c, where in-force breaking would cut the bond;
    ours evaluates only the converged state and keeps it."""
    sc = 0.02
    e_star = 0.9 * sc * R0
    fx = 18.0 * K * V * e_star / R0**2          # |F| = V^2 T = 18 K V e / r0^2
    ps = PeriSystem([[0, 0, 0], [R0, 0, 0]], [V, V], coeffs=(f"* * {K} {G} {DELTA2}",),
                    units="micro", margin=3000.0)
    trial_stretch = []

    def watch(lmp, ntimestep, nlocal, tag, x, f):
        trial_stretch.append((np.max(x[:nlocal, 0]) - R0) / R0)
        f[:] = 0.0

    ps.command("group left id 1", "group right id 2", "fix hold left setforce 0 0 0",
               f"fix pull right addforce {fx} 0 0", "fix_modify pull energy yes",
               "fix watch all external pf/callback 1 1",
               f"fix crack all peri/unsat/fracture pair 1 1 stretch {sc}")
    ps.lmp.set_fix_external_callback("watch", watch, ps.lmp)
    ps.command(f"peri/unsat/relax 0 dmax {5 * e_star} ftol 1e-2")
    assert max(trial_stretch) > 2 * sc, "no trial overshoot: the test lost its teeth"
    assert crack_vector(ps, 0) == 0
    assert ps.positions()[1, 0] - R0 == pytest.approx(e_star, rel=1e-6)
    ps.close()


def test_isolated_point_is_held(rundir):
    """Pulled past s_c at equilibrium: the bond breaks after the first relax and
    the freed point stays put (no wandering under its load, no NaN)."""
    sc = 0.01
    e_star = 1.5 * sc * R0
    fx = 18.0 * K * V * e_star / R0**2
    text = pulled_bond_input(f"pair_style peri/unsat\npair_coeff * * {K} {G} {DELTA2}",
                             "fix crack all peri/unsat/fracture pair 1 1 stretch 0.01", fx, 20.0)
    p = run_lmp(text, rundir, name="in.isolated")
    assert p.returncode == 0, p.stdout[-2000:]
    row = relax_table(p.stdout)[0]
    assert row["passes"] == 2 and row["broken"] == 1 and row["fnorm"] == 0.0
    d = read_dump(rundir / "out.dump")
    assert d["x"][1] - R0 == pytest.approx(e_star, rel=1e-4)
    assert "nan" not in p.stdout.lower() and "inf " not in p.stdout.lower()


# --- a clamped block: every bond's breaking load is known in closed form -----

def clamped_prediction(X, V, delta, g0, s_steps):
    """Clamped (y = X): theta = 0 and A_i = 3 sigma / m_i, so each bond works
    independently: w = r0 sigma^2 (1/m_i + 1/m_j) / (2 K) with omega = 1/r0."""
    n = len(X)
    D = np.linalg.norm(X[:, None, :] - X[None, :, :], axis=2)
    bonded = (D < delta) & ~np.eye(n, dtype=bool)
    m = np.array([np.sum(D[i, bonded[i]] * V[bonded[i]]) for i in range(n)])   # omega r0^2 V
    wc = wcrit(g0, delta)
    sig = np.array([van_genuchten(s, 20.0, 2.0, 0.0, 1.0) * s for s in s_steps])
    iu = np.argwhere(np.triu(bonded))
    coeff = D[iu[:, 0], iu[:, 1]] * (1 / m[iu[:, 0]] + 1 / m[iu[:, 1]]) / (2 * K)
    w = coeff[None, :] * sig[:, None] ** 2
    broke_at = np.where((w >= wc).any(0), (w >= wc).argmax(0), -1)   # step index or -1
    return iu, broke_at, bonded


def test_clamped_block_breaking_matches_hand_calculation(rundir):
    X, V = irregular_cloud(n_side=5, spacing=1000.0, jitter=0.2, seed=4)
    delta, g0, nsteps, smax = 2200.0, 4.0, 10, 100.0
    write_data(rundir / "block.data", X, V, margin=1000.0)
    s_steps = [smax * k / nsteps for k in range(1, nsteps + 1)]
    iu, broke_at, bonded = clamped_prediction(X, V, delta, g0, s_steps)
    per_step = [int(np.sum(broke_at == k)) for k in range(nsteps)]
    assert 0 < sum(per_step) < len(iu), "choose g0 so that some, not all, bonds break"

    text = f"""units micro
boundary m m m
atom_style peri
atom_modify map array
read_data block.data
pair_style peri/unsat
pair_coeff * * {K} {G} {delta}
fix hold all setforce 0 0 0
fix dry all suction/ramp 0 {smax} {nsteps}
fix crack all peri/unsat/fracture pair 1 1 energy {g0}
compute pa all peri/unsat/atom
peri/unsat/relax {nsteps}
write_dump all custom out.dump id c_pa[5] modify format float %.17g
"""
    p = run_lmp(text, rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    table = relax_table(p.stdout)
    assert [r["broken"] for r in table] == per_step
    first = next(k for k, n in enumerate(per_step) if n)
    assert next(r["step"] for r in table if r["broken"]) == first + 1

    # damage = broken reference volume fraction, exactly
    broken = np.zeros_like(bonded)
    for (i, j), k in zip(iu, broke_at):
        if k >= 0:
            broken[i, j] = broken[j, i] = True
    dmg = np.array([V[broken[i]].sum() / V[bonded[i]].sum() for i in range(len(X))])
    d = read_dump(rundir / "out.dump")
    np.testing.assert_allclose(d["c_pa[5]"], dmg, rtol=0, atol=1e-14)


# --- restrained bar on a bed: cracks only through restraint --------------------

def test_free_body_never_cracks_restrained_one_does(rundir):
    """Same soil and fracture energy: a free block dried to 40 MPa keeps every
    bond (and stays finite); on a bed it cracks."""
    p = run_lmp(bar_input(bed=False, nsteps=10, smax=4.0e4, g0=0.5), rundir, name="in.free")
    assert p.returncode == 0, p.stdout[-2000:]
    table = relax_table(p.stdout)
    assert len(table) == 10 and table[-1]["total"] == 0
    assert all(np.isfinite(r["fnorm"]) for r in table)
    d = read_dump(rundir / "out.dump")
    assert np.all(d["c_pa[5]"] == 0.0) and np.all(np.isfinite(d["x"]))

    p = run_lmp(bar_input(bed=True, nsteps=10, smax=4.0e4, g0=0.5), rundir, name="in.bed")
    assert p.returncode == 0, p.stdout[-2000:]
    assert relax_table(p.stdout)[-1]["total"] > 0


def test_rate_independence_staggered(rundir):
    """Halving (and quartering) the load increment moves the suction of first
    break by less than one coarse increment and leaves the final crack set, bond
    for bond, unchanged."""
    res = {}
    for n in (10, 20, 40):
        p = run_lmp(notched_bar_input(nsteps=n, dump=f"out{n}.dump"), rundir, name=f"in.rate{n}")
        assert p.returncode == 0, p.stdout[-2000:]
        table = relax_table(p.stdout)
        first = next(r["suction"] for r in table if r["broken"])
        res[n] = (first, crack_set(rundir / f"out{n}.dump"), table[-1]["total"])
    assert res[10][2] > 0
    for coarse, fine in ((10, 20), (20, 40)):
        assert abs(res[coarse][0] - res[fine][0]) < 100.0 / coarse
        assert res[coarse][2] == res[fine][2]
        np.testing.assert_allclose(res[coarse][1], res[fine][1], atol=1e-12)


def test_ranks_and_restart_give_the_same_cracks(rundir):
    ranks_and_restart_agree(rundir, notched_bar_input, notched_bar_continuation())


def test_single_mode_one_pass_per_step(rundir):
    p = run_lmp(bar_input(mode="single"), rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    table = relax_table(p.stdout)
    assert all(r["passes"] == 1 for r in table) and table[-1]["total"] > 0


def test_warns_when_a_force_fix_follows_the_fracture_fix(rundir):
    text = pulled_bond_input(f"pair_style peri/unsat\npair_coeff * * {K} {G} {DELTA2}",
                             "fix crack all peri/unsat/fracture pair 1 1 stretch 0.01", 1.0, 20.0)
    late = text.replace("fix crack all peri/unsat/fracture pair 1 1 stretch 0.01\n",
                        "fix crack all peri/unsat/fracture pair 1 1 stretch 0.01\n"
                        "fix late right addforce 1.0 0 0\n")
    p = run_lmp(late, rundir, name="in.late")
    assert p.returncode == 0, p.stdout[-2000:]
    assert "fix late (addforce) is defined after it" in p.stdout
    p = run_lmp(text, rundir, name="in.ok")
    assert "is defined after it" not in p.stdout


def test_bond_checks_after_a_set_up_re_sorts_the_atoms():
    """The fracture fix keeps per bond what does not change while the atoms
    keep their indices; every `run` starts again from neighbour build 0 and
    its set-up may re-sort the atoms.  Two bonded pairs of type 1 and one of
    type 2 (ids 3-4), held; after two bond checks at the reference, point 3
    moves to 800 below point 1, so sorting puts it first: the check there
    breaks bond 3-4 (stretch 0.625 > 0.05) and no other."""
    X = np.array([[0, 0, 0], [0, 1000, 0], [1000, 0, 0], [1000, 1000, 0],
                  [-6000, 0, 0], [-6000, 1000, 0.0]])
    ps = PeriSystem(X, [1.0e9] * 6, pair_style="peri/unsat",
                    coeffs=("1 1 4.9e4 1.88e4 1500.0", "2 2 4.9e4 1.88e4 1500.0", "1 2 0.0"),
                    types=[1, 1, 2, 2, 1, 1], ntypes=2, units="micro", margin=3000.0)
    ps.command("atom_modify sort 1 100.0", "fix hold all setforce 0 0 0",
               "fix crack all peri/unsat/fracture pair * * stretch 0.05",
               "compute dmg all peri/unsat/atom")
    for _ in range(2):
        ps.command("peri/unsat/relax 0 mode single")
    ps._order()
    order0 = ps.idx.copy()
    Y = X.copy()
    Y[2] = [0.0, 0.0, -800.0]
    ps.set_positions(Y)
    ps.command("peri/unsat/relax 0 mode single")
    ps._order()
    assert ps.idx[0] == 2 and order0[0] == 4    # the set-up re-sorted
    assert ps.lmp.extract_fix("crack", 0, 1, 0) == 1
    ps.command("run 0")
    damage = np.empty(6)
    damage[ps.idx] = ps.lmp.numpy.extract_compute("dmg", 1, 2)[:6, 4]
    np.testing.assert_array_equal(damage, [0, 0, 1, 1, 0, 0])
    ps.close()
