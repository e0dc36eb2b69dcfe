"""Short-range contact (paper eq. 21 with Silling-Askari's reference-safe
distance d = min(0.9 |X_j - X_i|, 2 r_sh)) against hand values and finite
differences; it acts only between points that share no intact bond."""

import numpy as np
import pytest

from builders import PeriSystem

K, G, V = 4.9e4, 1.88e4, 1.0e9          # units micro: kPa, um^3
CSH, RSH = 2.5e-8, 750.0                 # nN/um^6 (= 2.5e19 N/m^6), um

# two bonded pairs of different types; types 1 and 2 never bond (cross horizon 0)
X = np.array([[0, 0, 0], [0, 1000, 0], [1000, 0, 0], [1000, 1000, 0.0]])
TYPES = [1, 1, 2, 2]
COEFFS = (f"1 1 {K} {G} 1500.0", f"2 2 {K} {G} 1500.0", "1 2 0.0")


def system(contact=True):
    style = f"peri/unsat contact {CSH} {RSH}" if contact else "peri/unsat"
    return PeriSystem(X, [V] * 4, pair_style=style, coeffs=COEFFS, types=TYPES, ntypes=2,
                      units="micro", margin=3000.0)


def test_contact_vanishes_in_reference_configuration():
    ps = system()
    E, F = ps.evaluate()
    assert E == 0.0 and np.all(F == 0.0)
    ps.close()


def test_contact_force_and_energy_match_hand_values():
    ps = system()
    ps.evaluate()
    Y = X.copy()
    Y[2, 0] = 800.0                       # point 3 (type 2) moves to r = 800 of point 1
    ps.set_positions(Y)
    E, F = ps.evaluate()
    d = 0.9 * 1000.0                      # min(0.9 |X_3 - X_1|, 2 r_sh = 1500)
    f_hand = CSH * V * V * (1.0 - 800.0 / d)
    # point 1 keeps its bond to point 2 unstretched: its force is the contact alone
    assert F[0] == pytest.approx([-f_hand, 0.0, 0.0], rel=1e-12, abs=1e-9 * f_hand)

    # energy: finite differences of E along point 1's x give its force
    h = 1e-3
    Es = []
    for sgn in (+1, -1):
        Z = Y.copy()
        Z[0, 0] += sgn * h
        ps.set_positions(Z)
        Es.append(ps.evaluate()[0])
    assert -(Es[0] - Es[1]) / (2 * h) == pytest.approx(F[0, 0], rel=1e-6)
    ps.close()


def test_no_contact_across_an_intact_bond():
    """Points 1 and 2 share a bond: pressing them to r = 800 < d gives exactly
    the bond force, with or without the contact keyword."""
    Y = X.copy()
    Y[1, 1] = 800.0
    out = []
    for contact in (True, False):
        ps = system(contact)
        ps.evaluate()
        ps.set_positions(Y)
        out.append(ps.evaluate())
        ps.close()
    assert out[0][0] == out[1][0]
    assert np.array_equal(out[0][1], out[1][1])


def test_contact_after_the_bond_breaks():
    """Chain 4-1-2-3 along y, one type: break bond 1-2 (stretch criterion) by
    pulling 2 and 3 away together, then press 2 onto 1: the hand contact force
    appears, while the unstretched bonds 4-1 and 2-3 add nothing."""
    Xc = np.array([[0, -1000, 0], [0, 0, 0], [0, 1000, 0], [0, 2000, 0.0]])[[1, 2, 3, 0]]
    ps = PeriSystem(Xc, [V] * 4, pair_style=f"peri/unsat contact {CSH} {RSH}",
                    coeffs=(f"* * {K} {G} 1500.0",), units="micro", margin=3000.0)
    ps.command("fix hold all setforce 0 0 0",
               "fix crack all peri/unsat/fracture pair 1 1 stretch 0.05")
    Y = Xc.copy()
    Y[1:3, 1] += 100.0                    # bond 1-2 at stretch 0.1, the others unstretched
    ps.set_positions(Y)
    ps.command("peri/unsat/relax 0 mode single")
    assert ps.lmp.extract_fix("crack", 0, 1, 0) == 1
    Y[1:3, 1] -= 300.0                    # 2 at r = 800 from 1, below d = 900
    ps.set_positions(Y)
    ps.command("unfix hold")
    E, F = ps.evaluate()
    f_hand = CSH * V * V * (1.0 - 800.0 / 900.0)
    assert F[0] == pytest.approx([0.0, -f_hand, 0.0], rel=1e-12, abs=1e-9 * f_hand)
    assert F[1] == pytest.approx([0.0, f_hand, 0.0], rel=1e-12, abs=1e-9 * f_hand)
    ps.close()


def test_contact_engages_in_the_run_in_which_the_bond_broke():
    """The contact loop visits only pairs without an intact bond; a pair whose
    bond breaks inside a run must join it without a neighbour build.  Chain
    A-B-C along y, A held: B and C pulled 1000 um away breaks A-B (stretch 1 >
    0.05) at the first bond check of mode dynamic, and a force F = 0.2 c_sh V^2
    then pushes B onto A.  The skin of 20 mm keeps the list of the set-up for
    the whole run, and B settles where contact balances F:
    r = d (1 - F / (c_sh V^2)) = 0.8 x 900 um, the B-C bond unstretched."""
    Xc = np.array([[0, 0, 0], [0, 1000, 0], [0, 2000, 0.0]])
    ps = PeriSystem(Xc, [V] * 3, pair_style=f"peri/unsat contact {CSH} {RSH}",
                    coeffs=(f"1 1 {K} {G} 1500.0", f"2 2 {K} {G} 1500.0", f"1 2 {K} {G} 1500.0"),
                    types=[1, 2, 2], ntypes=2, units="micro", margin=30000.0)
    F = 0.2 * CSH * V * V
    ps.command("neighbor 20000 bin", "group a id 1", "group b id 2", "fix hold a setforce 0 0 0",
               f"fix push b addforce 0 {-F} 0",
               "fix crack all peri/unsat/fracture pair 1 2 stretch 0.05 pair 2 2 energy off stretch off")
    Y = Xc.copy()
    Y[1:, 1] += 1000.0
    ps.set_positions(Y)
    ps.command("peri/unsat/relax 0 mode dynamic check 1 ftol 1e-3")
    assert ps.lmp.extract_fix("crack", 0, 1, 0) == 1
    P = ps.positions()
    assert np.linalg.norm(P[1] - P[0]) == pytest.approx(0.8 * 900.0, rel=1e-6)
    assert np.linalg.norm(P[2] - P[1]) == pytest.approx(1000.0, rel=1e-6)
    ps.close()


CLOUD_IN = """units micro
boundary m m m
atom_style peri
atom_modify map array
newton {newton}
read_data cloud.data
pair_style peri/unsat contact {c} {r}
pair_coeff 1 1 {K} {G} 2600.0
pair_coeff 2 2 {K} {G} 2600.0
pair_coeff 1 2 0.0
compute pe all pe
thermo_style custom step pe
thermo_modify format float %.17g
run 0
variable dx atom -0.15*x
variable dy atom -0.15*y
variable dz atom -0.15*z
displace_atoms all move v_dx v_dy v_dz units box     # unbonded 1-2 neighbours now overlap
run 0
write_dump all custom state.dump id fx fy fz modify format float %.17g
"""


@pytest.mark.mpi
@pytest.mark.parametrize("newton", ["on", "off"])
def test_contact_one_vs_two_ranks_and_newton(rundir, newton):
    """Two interleaved types without cross bonds, compressed by 15 %: contact acts
    between them; forces agree on 1 and 2 ranks, newton on and off, and sum to 0."""
    from builders import dump_columns, irregular_cloud, write_data
    X, Vv = irregular_cloud(n_side=7, spacing=1000.0, jitter=0.15, seed=11)
    types = 1 + (np.arange(len(X)) % 2)
    write_data(rundir / "cloud.data", X, Vv, types=types, ntypes=2, margin=2000.0)
    text = CLOUD_IN.format(newton=newton, c=CSH, r=RSH, K=K, G=G)
    f = ("fx", "fy", "fz")
    F = {n: dump_columns(text, rundir, "state.dump", f, nprocs=n) for n in (1, 2)}
    # without contact, a uniformly scaled body of two unbonded lattices has forces
    # only from the bonds; contact must add a clear repulsion
    F0 = dump_columns(text.replace(f"contact {CSH} {RSH}", ""), rundir, "state.dump", f)
    assert np.abs(F[1] - F0).max() > 1e-3 * np.abs(F0).max()
    assert np.abs(F[1] - F[2]).max() <= 1e-12 * np.abs(F[1]).max()
    assert np.abs(F[1].sum(0)).max() <= 1e-9 * np.abs(F[1]).max()


def test_contact_after_a_set_up_re_sorts_the_atoms():
    """Every `run` starts again from neighbour build 0, and its set-up may
    re-sort the atoms: the contact pairs found for one run must not be taken
    for the next.  The four points above and a bonded pair of type 1 far off
    (x = -6000), which sorts first; after runs at the reference, point 3
    (type 2, bonded to 4 only) moves to 800 below point 1, so sorting puts it
    first, in a slot of the far pair: the run there gives points 1 and 3 the
    hand contact force (d = 900) on top of the forces without contact."""
    Xs = np.vstack([X, [[-6000, 0, 0], [-6000, 1000, 0.0]]])
    Y = Xs.copy()
    Y[2] = [0.0, 0.0, -800.0]
    out = []
    for contact in (True, False):
        style = f"peri/unsat contact {CSH} {RSH}" if contact else "peri/unsat"
        ps = PeriSystem(Xs, [V] * 6, pair_style=style, coeffs=COEFFS, types=TYPES + [1, 1],
                        ntypes=2, units="micro", margin=3000.0)
        ps.command("atom_modify sort 1 100.0")
        ps.evaluate()
        ps.evaluate()    # a run whose neighbour lists are those of the next
        order0 = ps.idx.copy()
        ps.set_positions(Y)
        out.append(ps.evaluate()[1])
        assert ps.idx[0] == 2 and order0[0] == 4    # the set-up re-sorted
        ps.close()
    f_hand = CSH * V * V * (1.0 - 800.0 / (0.9 * 1000.0))
    np.testing.assert_allclose(out[0][0] - out[1][0], [0.0, 0.0, f_hand],
                               rtol=1e-9, atol=1e-9 * f_hand)
    np.testing.assert_allclose(out[0][2] - out[1][2], [0.0, 0.0, -f_hand],
                               rtol=1e-9, atol=1e-9 * f_hand)
