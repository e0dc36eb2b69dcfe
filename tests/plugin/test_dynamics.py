"""peri/unsat/relax mode dynamic (damped explicit dynamics) and dstress
sub-steps: the stiffness bound that sets its time step against a
finite-difference stiffness matrix, the settled state against the closed-form
free shrinkage and the minimiser's equilibrium, ranks and restart, sub-step
counts by hand, and the refusals."""

import re

import numpy as np
import pytest

from builders import (MICRO_LATTICE, PeriSystem, block, irregular_cloud, notched_bar_continuation,
                      notched_bar_input, placed_points, ranks_and_restart_agree, read_dump,
                      relax_table, relaxed_blocks, run_lmp)
from refmodel import van_genuchten

K, G = 4.9e7, 1.88e7


def fd_stiffness(sysm, Y, h=1e-9):
    """K = -dF/dy by central differences (3n x 3n)."""
    n = len(Y)
    Kmat = np.zeros((3 * n, 3 * n))
    for b in range(3 * n):
        Yp, Ym = Y.copy(), Y.copy()
        Yp.flat[b] += h
        Ym.flat[b] -= h
        sysm.set_positions(Yp)
        Fp = sysm.evaluate()[1]
        sysm.set_positions(Ym)
        Fm = sysm.evaluate()[1]
        Kmat[:, b] = -(Fp - Fm).ravel() / (2 * h)
    sysm.set_positions(Y)
    return Kmat


def deformed_cloud(s, broken, Kb=K, contact=False):
    """A 64-point irregular cloud at a randomly deformed state under suction
    s: compute peri/unsat/atom columns 7-13 (the row bound k_i and the block
    bound D_i) and the finite-difference stiffness there.  broken: bonds of
    one point broken first by a critical stretch at a stretched, held state
    (point 0, or with contact the middle point, then pushed 0.15 mm back into
    contact with a former partner under c_sh 2.5e21 N/m^6, 100 times the
    shipped inputs' value, so that contact is the stiffest term)."""
    X, V = irregular_cloud(n_side=4, spacing=1e-3, jitter=0.25, seed=3)
    style = "peri/unsat contact 2.5e21 1e-3" if contact else "peri/unsat"
    sysm = PeriSystem(X, V, pair_style=style, coeffs=(f"* * {Kb} {G} 2.6e-3",))
    try:
        sysm.command("compute pa all peri/unsat/atom")
        sysm.evaluate()
        if broken:
            sysm.command("fix crack all peri/unsat/fracture pair 1 1 stretch 1.0e-3")
        rng = np.random.default_rng(1)
        Y = X + rng.normal(0.0, 2e-6, X.shape)
        sysm.set_positions(Y)
        sysm.set_suction(s)
        p = np.argmin(np.linalg.norm(X - X.mean(0), axis=1)) if contact else 0
        if broken:
            Yb = Y.copy()
            Yb[p] += [1.5e-5, 0.0, 0.0]
            sysm.set_positions(Yb)
            sysm.command("fix hold all setforce 0.0 0.0 0.0", "peri/unsat/relax 0 mode single",
                         "unfix hold")
            if contact:
                Y = Y.copy()
                Y[p] -= [1.5e-4, 0.0, 0.0]
            sysm.set_positions(Y)
        sysm.evaluate()
        if contact:   # some former partners of point p are within their contact distance
            r0 = np.linalg.norm(X - X[p], axis=1)
            r = np.linalg.norm(Y - Y[p], axis=1)
            assert np.any((r0 > 0) & (r0 < 2.6e-3) & (r < 0.9 * r0))
        sysm._order()
        cols = np.empty((sysm.n, 7))
        cols[sysm.idx] = sysm.lmp.numpy.extract_compute("pa", 1, 2)[: sysm.n, 6:13]
        Kmat = fd_stiffness(sysm, Y)
    finally:
        sysm.close()
    return cols, Kmat


@pytest.mark.parametrize("s,broken", [(0.0, False), (30e3, False), (30e3, True)])
def test_stiffness_bound_covers_every_row_of_the_fd_stiffness(s, broken):
    """Column 7 of compute peri/unsat/atom bounds the block row sums
    sum_l ||K_il||_2 of the stiffness at a deformed state (the property the
    dynamics' stable time step rests on), also with broken bonds (the
    dilatation term then carries the 2m - m_intact correction)."""
    cols, Kmat = deformed_cloud(s, broken)
    kb = cols[:, 0]
    n = len(kb)
    rows = np.array([sum(np.linalg.norm(Kmat[3 * i:3 * i + 3, 3 * l:3 * l + 3], 2)
                         for l in range(n)) for i in range(n)])
    assert np.all(kb > 0)
    assert np.all(rows <= kb * (1 + 1e-6)), (rows / kb).max()
    # and not uselessly loose: the largest eigenvalue within a factor 10
    lam = np.linalg.eigvalsh(0.5 * (Kmat + Kmat.T)).max()
    assert lam <= kb.max() < 10.0 * lam, (kb.max(), lam)


def block_diagonal(cols):
    """The 3n x 3n block-diagonal matrix of per-atom (xx yy zz xy xz yz)."""
    n = len(cols)
    D = np.zeros((3 * n, 3 * n))
    for i, (xx, yy, zz, xy, xz, yz) in enumerate(cols):
        D[3 * i:3 * i + 3, 3 * i:3 * i + 3] = [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]
    return D


@pytest.mark.parametrize("s,broken,Kb,contact", [(0.0, False, K, False), (30e3, False, K, False),
                                                 (30e3, True, K, False), (30e3, True, 10 * K, False),
                                                 (30e3, True, K, True)])
def test_block_bound_lies_above_the_fd_stiffness(s, broken, Kb, contact):
    """Columns 8-13 of compute peri/unsat/atom, the block-diagonal bound D of
    mode dynamic's `mass block`: D - K is positive semi-definite for the
    finite-difference stiffness K of a deformed cloud (so 4 M - K > 0 with
    M = D / (4 safety^2): a stable step), with suction and broken bonds; and
    D is tighter than the scalar row bound (the largest eigenvalue of
    D^-1/2 K D^-1/2 is nearer 1 than that of diag(k)^-1 K).  The bulk
    modulus 10 K (Poisson's ratio 0.49) makes the dilatation coupling the
    larger part; the contact case puts a contact pair in it."""
    cols, Kmat = deformed_cloud(s, broken, Kb, contact)
    Ks = 0.5 * (Kmat + Kmat.T)
    D = block_diagonal(cols[:, 1:])
    gap = np.linalg.eigvalsh(D - Ks).min()
    assert gap >= -1e-6 * np.abs(D).max(), gap / np.abs(D).max()
    w, U = np.linalg.eigh(D)
    assert w.min() > 0
    Dm = U @ np.diag(w ** -0.5) @ U.T
    lam_block = np.linalg.eigvalsh(Dm @ Ks @ Dm).max()
    kd = np.repeat(cols[:, 0], 3) ** -0.5
    lam_scalar = np.linalg.eigvalsh(kd[:, None] * Ks * kd[None, :]).max()
    assert lam_scalar < lam_block <= 1.0 + 1e-6, (lam_scalar, lam_block)


@pytest.mark.parametrize("mass", ["adr", "block", "physical"])
def test_dynamic_free_body_settles_to_the_closed_form_shrinkage(mass):
    """Irregular free body, uniform suction: the settled state is the uniform
    contraction eps = -S_r s / (3K) (the same closed form as the minimiser's
    test, units micro)."""
    Km, Gm, s = 4.9e4, 1.88e4, 150.0
    X, V = irregular_cloud(n_side=6, spacing=1e3, jitter=0.3, seed=21)
    sysm = PeriSystem(X, V, coeffs=(f"* * {Km} {Gm} 2600",), units="micro")
    try:
        sysm.command("set group all density 1.8", f"fix ramp all suction/ramp {s} {s} 1",
                     f"peri/unsat/relax 1 mode dynamic mass {mass} ftol 1e-9")
        Y = sysm.positions()
    finally:
        sysm.close()
    eps = -van_genuchten(s, sa=20.0) * s / (3.0 * Km)
    Xc, Yc = X - X.mean(0), Y - Y.mean(0)
    if mass == "block":
        # anisotropic masses do not conserve the angular momentum of the
        # fictitious motion (v x M v != 0): a free body may settle rotated
        # (a rigid motion, as much an equilibrium); undo the best rotation
        U, _, Wt = np.linalg.svd(Yc.T @ Xc)
        Rot = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Wt)]) @ Wt
        Yc = Yc @ Rot
    u = Yc - Xc
    R = np.linalg.norm(Xc, axis=1).max()
    err = np.linalg.norm(u - eps * Xc, axis=1) / (abs(eps) * R)
    assert err.max() < 1e-5, err.max()


CENTRE_SPRING = MICRO_LATTICE + """region box block -0.5 2.5 -0.5 2.5 -0.5 2.5
create_box 1 box
create_atoms 1 box
set group all volume 1.0e9
set group all density 1.8
pair_style peri/unsat
pair_coeff 1 1 4.9e4 1.88e4 1500.0
group centre id 14
group rim subtract all centre
fix hold rim setforce 0.0 0.0 0.0
displace_atoms centre move {u0} 0.0 0.0 units box
dump d centre custom 1 traj.dump id x
dump_modify d format float %.17g
peri/unsat/relax 0 mode dynamic mass adr ftol 1e-12 {damp}
"""


def dump_track(path):
    """x of a one-atom dump by timestep (the last frame of each step)."""
    lines = path.read_text().splitlines()
    track = {}
    for k, ln in enumerate(lines):
        if ln.startswith("ITEM: TIMESTEP"):
            track[int(lines[k + 1])] = float(lines[k + 9].split()[1])
    return np.array([track[n] for n in sorted(track)])


@pytest.mark.parametrize("damp", [None, 1.0, 0.5, 0.25])
def test_damping_is_its_share_of_twice_the_motions_frequency(rundir, damp):
    """The middle point of a 3 x 3 x 3 cube, its 26 neighbours held, moved
    by u0 along x: by the cube's symmetry a one-degree-of-freedom spring,
    F = -k u.  With dt = 1 the first step gives a = k / M = 2 (1 - u1 / u0);
    the Rayleigh quotient of each step is then a, so c = min(2 damp sqrt(a),
    2) and the central-difference recurrence v' = ((2 - c) v + 2 F / M) /
    (2 + c), u' = u + v' gives the whole track by hand (damp 1 where the
    keyword is left out)."""
    u0 = 1.0e-3
    text = CENTRE_SPRING.format(u0=u0, damp="" if damp is None else f"damp {damp}")
    p = run_lmp(text, rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    u = dump_track(rundir / "traj.dump") - 1000.0
    assert len(u) > 40 and u[0] == pytest.approx(u0, rel=1e-9)
    a = 2.0 * (1.0 - u[1] / u[0])
    assert 0.1 < a < 4.0
    c = min(2.0 * (1.0 if damp is None else damp) * np.sqrt(a), 2.0)
    ref = [u[0], u[1]]
    v = u[1] - u[0]
    for _ in range(38):
        v = ((2.0 - c) * v - 2.0 * a * ref[-1]) / (2.0 + c)
        ref.append(ref[-1] + v)
    np.testing.assert_allclose(u[:40], ref, rtol=0, atol=1e-5 * u0)


CONTACT_PUSH = """units micro
boundary m m m
atom_style peri
atom_modify map array
lattice sc 1000.0
region box block -0.5 2.5 -0.5 2.5 -0.5 3.5
create_box 2 box
region lo block -0.5 2.5 -0.5 2.5 -0.5 1.5
region hi block -0.5 2.5 -0.5 2.5 1.5 3.5
create_atoms 1 region lo
create_atoms 2 region hi
set group all volume 1.0e9
set group all density 1.8
group held type 1
group free type 2
pair_style peri/unsat contact {csh} 750
pair_coeff 1 1 4.9e4 1.88e4 1500.0
pair_coeff 2 2 4.9e4 1.88e4 1500.0
pair_coeff 1 2 0.0
neighbor 300.0 bin
fix hold held setforce 0.0 0.0 0.0
fix push free addforce 0.0 0.0 {push}
peri/unsat/relax 0 mode dynamic mass {mass} ftol 1e-2
write_dump all custom out.dump id type x y z modify format float %.17g
"""


@pytest.mark.parametrize("mass", ["adr", "block"])
def test_dynamics_settles_on_a_contact_that_engages_on_the_way(rundir, mass):
    """Two 3 x 3 x 2 cubes of types that never bond, 1 mm apart (contact
    distance d = 0.9 mm; c_sh 2.5e21 N/m^6, 100 times the shipped inputs',
    so that a pair in contact is about 100 times as stiff along it as a bond,
    c_sh V^2 / d = 2.8e9 nN/um against omega V^2 (B_i + B_j) = 2.4e7); the
    upper one, free, pushed down by 1 mN per point onto the held lower one.
    It starts beyond 1.1 d, so neither bound counts the pairs, and contact
    engages during the dynamics: the masses are made anew then, the motion
    stays stable, and the settled state carries the load on the nine
    vertical contact pairs, each c_sh V^2 (1 - r / d) by hand, to the
    tolerance."""
    push, csh = -1.0e6, 2.5e-6                               # nN per point, nN/um^6
    p = run_lmp(CONTACT_PUSH.format(push=push, mass=mass, csh=csh), rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    rows = relax_table(p.stdout)
    assert rows[0]["converged"], rows
    if mass == "block":
        renewed = int(p.stdout.split("masses made anew ")[1].split()[0])
        assert renewed >= 1, p.stdout[-1500:]
    d = read_dump(rundir / "out.dump")
    X = np.c_[d["x"], d["y"], d["z"]]
    lo, hi = X[d["type"] == 1], X[d["type"] == 2]
    carried = 0.0
    for a in lo:
        for b in hi:
            r = np.linalg.norm(b - a)
            rref = np.linalg.norm(np.round(b / 1000.0) - np.round(a / 1000.0))
            dist = min(0.9 * 1000.0 * rref, 1500.0)
            if r < dist:
                assert rref == 1.0                             # only the vertical pairs touch
                carried += csh * 1.0e9 ** 2 * (1.0 - r / dist)
    ftol_abs = 1e-2 * 1.0e6 * 1e-6 * 4.9e4                   # ftol x face area x 1e-6 K
    assert carried == pytest.approx(-push * len(hi), abs=len(hi) * ftol_abs)


def test_dynamic_reaches_the_minimisers_equilibrium(rundir):
    """Block pinned at its base, no breaking: mode dynamic (every mass)
    settles where CG does, to 1e-5 of the largest displacement; load steps
    after the first start warm and cost a few tens of force evaluations."""
    dyn = ("dynamic", "dynamic mass block", "dynamic mass physical")
    res, umax = relaxed_blocks(rundir, ("staggered",) + dyn)
    xs = res["staggered"][0]
    for mode in dyn:
        x, rows = res[mode]
        assert np.abs(x - xs).max() < 1e-5 * umax, (mode, np.abs(x - xs).max() / umax)
        assert max(r["fevals"] for r in rows[2:]) <= 50, rows


def dynamic_bar(relax_steps=20, mass="adr", check=5, damp=1.0, **kw):
    """The notched bar of test_fracture in mode dynamic."""
    text = notched_bar_input(relax_steps=relax_steps, **kw)
    old = f"peri/unsat/relax {relax_steps}\n"
    assert old in text
    return text.replace(old, f"peri/unsat/relax {relax_steps} mode dynamic check {check} "
                        f"mass {mass} damp {damp:g}\n")


@pytest.mark.mpi
@pytest.mark.parametrize("mass,damp", [("adr", 1.0), ("block", 1.0), ("block", 0.5)])
def test_dynamic_cracks_on_one_and_two_ranks_and_across_a_restart(rundir, mass, damp):
    ranks_and_restart_agree(
        rundir, lambda **kw: dynamic_bar(mass=mass, damp=damp, **kw),
        notched_bar_continuation(f"peri/unsat/relax 16 mode dynamic check 5 mass {mass} "
                                 f"damp {damp:g}"),
        mode_text=f"mass {mass}, safety 0.9, damp {damp:g})")


def with_screen(text, rule, screen):
    """A notched bar's input with the criteria `rule` for soil bonds and the
    fracture fix's screen."""
    assert "pair 1 1 energy 8.0" in text
    text = text.replace("pair 1 1 energy 8.0", f"pair 1 1 {rule}")
    return text.replace("pair 1 2 energy off stretch off",
                        f"pair 1 2 energy off stretch off screen {screen}")


def screened_bar(rule, screen, **kw):
    """The notched bar in mode dynamic (checks every 3 steps, block masses)
    with the criteria `rule` and the screen."""
    return with_screen(dynamic_bar(mass="block", check=3, **kw), rule, screen)


# the first bar cracks in tension (the screen's stretch slope decides), the
# second by the tangential criterion (its rotation term decides: without it
# 2,679 bonds break instead of 2,696)
@pytest.mark.parametrize("rule", ["energy off stretch 6e-5 shear 9e-5",
                                  "energy off stretch 1e-4 shear 3e-5"])
def test_screened_checks_break_the_bonds_of_full_checks(rundir, rule):
    """A screened check leaves out only the bonds its bound keeps below their
    criterion, so the run is the run of full checks to the last bit (every
    position, every damage), while most checks are screened and evaluate a
    small share of the bonds.  Fails with the bound's stretch slope left out
    (the first rule: 455 bonds instead of 458) or its rotation term (the
    second)."""
    out = {}
    for screen in ("yes", "no"):
        p = run_lmp(screened_bar(rule, screen, dump=f"{screen}.dump"), rundir,
                    name=f"in.{screen}")
        assert p.returncode == 0, p.stdout[-2000:]
        line = next(ln for ln in p.stdout.splitlines() if "bond checks screened" in ln)
        table = relax_table(p.stdout)
        out[screen] = (table, int(line.split("dynamic: ")[1].split()[0]),
                       float(line.split("evaluating ")[1].split()[0]),
                       (rundir / f"{screen}.dump").read_bytes())
    yes, no = out["yes"], out["no"]
    assert yes[0][-1]["total"] > 300 and yes[0] == no[0]
    assert yes[3] == no[3]
    assert no[1] == 0 and yes[1] > 0.5 * sum(r["passes"] for r in yes[0])
    assert yes[2] < 40.0, yes[2]    # 9 % and 31 %


@pytest.mark.mpi
def test_screened_checks_on_one_and_two_ranks_and_across_a_restart(rundir):
    """The tangential bar with screened checks: the same cracks on 1 and 2
    ranks (a ghost end's F is computed by its owner for the checks that need
    it) and after a restart (which keeps no reference: its first check is full)."""
    rule = "energy off stretch 1e-4 shear 3e-5"
    ranks_and_restart_agree(
        rundir, lambda **kw: screened_bar(rule, "yes", **kw),
        with_screen(notched_bar_continuation("peri/unsat/relax 16 mode dynamic check 3 mass block"),
                    rule, "yes"),
        mode_text="bond checks screened")


def test_the_scene_defaults_of_mode_dynamic_are_the_commands_own(rundir):
    """The driver writes check, mass, safety and damp only where a scene sets them
    apart from the schema's defaults, so those must be the values the relax
    command takes without them: its header line names them."""
    from pydriver.schema import lookup

    p = run_lmp(block(nsteps=1, relax="peri/unsat/relax 1 mode dynamic"), rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    header = next(ln for ln in p.stdout.splitlines() if "mode dynamic (" in ln)
    assert (f"(bond checks every {lookup('solver.check').default} steps, "
            f"mass {lookup('solver.mass').default}, "
            f"safety {lookup('solver.safety').default:g}, "
            f"damp {lookup('solver.damp').default:g})") in header, header


def test_dstress_sub_steps_by_hand(rundir):
    """One load step 0 -> 20 kPa, van Genuchten sa 20 kPa, n 2:
    S_r s = 20 t / sqrt(1 + t^2) kPa at t = s / 20 kPa.  The fewest equal
    parts with no rise above 5 kPa is 4 (3 parts: 6.32 kPa in the first);
    the sub-step lines show S_r s = 4.851, 8.944, 12.0, 14.142 kPa."""
    p = run_lmp(block(smax=20.0, nsteps=1, relax="peri/unsat/relax 1 mode single dstress 5.0"),
                rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    lines = [ln for ln in p.stdout.splitlines() if "load step 1 sub-step" in ln]
    assert len(lines) == 4 and all("of 4" in ln for ln in lines), lines
    sig = [float(ln.split("Sr*s ")[1].split(",")[0]) for ln in lines]
    t = np.arange(1, 5) / 4.0
    np.testing.assert_allclose(sig, 20.0 * t / np.sqrt(1 + t * t), rtol=1e-5)
    assert relax_table(p.stdout)[0]["sub"] == 4


@pytest.mark.parametrize("relax,msg", [
    ("mode single check 5", "keyword check applies to mode dynamic only"),
    ("mode staggered mass physical", "keyword mass applies to mode dynamic only"),
    ("mode dynamic adapt 0.1", "keyword adapt applies to the quasi-static modes"),
    ("mode dynamic ftol/pass 1e-4", "keyword ftol/pass applies to the quasi-static modes"),
    ("mode dynamic safety 1.5", "safety 1.5 must be in (0, 1]"),
    ("mode dynamic damp 0", "damp 0 must be in (0, 1]"),
    ("mode dynamic damp 1.2", "damp 1.2 must be in (0, 1]"),
    ("mode staggered damp 0.5", "keyword damp applies to mode dynamic only"),
    ("mode dynamic mass heavy", "mass 'heavy' must be adr, block or physical"),
    ("dstress -1", "dstress -1 must be positive"),
    ("dstress 2 adapt 0.1", "dstress and adapt both sub-step the load"),
    ("mode wobbly", "must be staggered, single, dynamic or newton"),
    ("mode newton eta 0", "eta 0 must be in (0, 1)"),
    ("mode newton eta 1", "eta 1 must be in (0, 1)"),
    ("mode newton refactor -1", "refactor -1 must be >= 0"),
    ("mode staggered eta 0.1", "keyword eta applies to mode newton only"),
    ("mode dynamic refactor 5", "keyword refactor applies to mode newton only"),
])
def test_mode_keyword_refusals(rundir, relax, msg):
    p = run_lmp(block(relax=f"peri/unsat/relax 2 {relax}"), rundir)
    assert p.returncode != 0 and msg in p.stdout, p.stdout[-1500:]


MOVING_MODES = [("dynamic", "PERI_UNSAT_DYNAMICS"), ("newton", "PERI_UNSAT_NEWTON")]


@pytest.mark.parametrize("mode,internal", MOVING_MODES)
def test_moving_modes_refuse_a_second_integrator_and_a_user_defined_fix(rundir, mode, internal):
    p = run_lmp(block(relax=f"fix move all nve\nperi/unsat/relax 2 mode {mode}"), rundir)
    assert p.returncode != 0 and "fix move (style nve) integrates them too" in p.stdout
    p = run_lmp(block(relax=f"fix {internal} all {internal}"), rundir)
    assert p.returncode != 0 and "internal to peri/unsat/relax" in p.stdout


@pytest.mark.parametrize("mode,internal", MOVING_MODES)
def test_moving_modes_fix_is_gone_after_the_command(rundir, mode, internal):
    """A later run of the user's must not move atoms by the relax command's
    internal fix: after it, 'run 5' moves no atom (no integrator defined)."""
    p = run_lmp(block(relax=f"peri/unsat/relax 2 mode {mode}\n"
                      "write_dump all custom a.dump id x y z modify format float %.17g\n"
                      "run 5\n"
                      "write_dump all custom b.dump id x y z modify format float %.17g"),
                rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    a, b = read_dump(rundir / "a.dump"), read_dump(rundir / "b.dump")
    assert np.array_equal(a["x"], b["x"]) and np.array_equal(a["z"], b["z"])


# --- compute peri/unsat/bond/local ----------------

def test_bond_local_lists_every_bond_once_with_its_state(rundir):
    """Four points on a line 1 mm apart, nearest-neighbour bonds, held; point 4
    then moved 3 um out: bond 3-4 at stretch 3e-3 > s_c = 1e-3 breaks.  Rows
    (each bond once, lower tag first): 1-2 and 2-3 intact at zero stretch and
    work, 3-4 broken at mechanical stretch 3e-3 with positive work, reference
    length 1000 um and current length 1003 um; 'broken' lists 3-4 only."""
    text = placed_points([0.0, 1000.0, 2000.0, 3000.0], [1] * 4, 1, 6000) + """pair_style peri/unsat
pair_coeff 1 1 4.9e4 1.88e4 1200.0
fix hold all setforce 0.0 0.0 0.0
fix crack all peri/unsat/fracture pair 1 1 stretch 1e-3
compute bl all peri/unsat/bond/local
compute bb all peri/unsat/bond/local broken
run 0 post no
set atom 4 x 3003.0
peri/unsat/relax 0
write_dump all local all.dump index c_bl[1] c_bl[2] c_bl[3] c_bl[4] c_bl[5] c_bl[6] c_bl[7]
write_dump all local broken.dump index c_bb[1] c_bb[2] c_bb[3] c_bb[4] c_bb[5] c_bb[6] c_bb[7]
"""
    p = run_lmp(text, rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    from pydriver.post import read_local
    rows = read_local(rundir / "all.dump")
    order = np.argsort(rows[:, 0])
    rows = rows[order]
    np.testing.assert_array_equal(rows[:, :3], [[1, 2, 1], [2, 3, 1], [3, 4, 0]])
    np.testing.assert_allclose(rows[:2, 3:5], 0.0, atol=1e-15)
    assert rows[2, 3] == pytest.approx(3e-3, rel=1e-12) and rows[2, 4] > 0
    np.testing.assert_allclose(rows[:, 5], 1000.0)
    np.testing.assert_allclose(rows[:, 6], [1000.0, 1000.0, 1003.0])
    broken = read_local(rundir / "broken.dump")
    np.testing.assert_array_equal(broken[:, :3], [[3, 4, 0]])


def test_dynamic_stops_at_the_timer_timeout(rundir):
    """LAMMPS' `timer timeout` ends a dynamic relaxation that cannot settle
    (tolerance below round-off): the row says timeout and the stepping stops,
    within seconds, not after the whole budget."""
    import time
    t0 = time.time()
    p = run_lmp(block(relax="timer timeout 0:00:02 every 10\n"
                      "peri/unsat/relax 2 mode dynamic ftol 1e-16 budget 100000000"), rundir,
                timeout=120)
    assert p.returncode == 0, p.stdout[-2000:]
    rows = relax_table(p.stdout)
    assert len(rows) == 1 and not rows[0]["converged"] and rows[0]["reason"] == "timeout", rows
    assert time.time() - t0 < 60



@pytest.mark.parametrize("nprocs", [1, pytest.param(2, marks=pytest.mark.mpi)])
def test_dynamic_relax_leaves_the_energy_and_pressure_of_its_last_state(rundir, nprocs):
    """Mode dynamic relaxes a load step in one LAMMPS run that a bond check
    ends at a settled state, before the run's last step, where LAMMPS would
    tally the energy and print its thermo output; the energy, pressure and
    per-atom energy read after the command are those that `run 0` computes
    at the same state (to round-off: the sums' order)."""
    show = 'print "{} $(pe:%.17g) $(press:%.17g) $(c_esum:%.17g)"\n'
    text = dynamic_bar(relax_steps=4, extra_after=show.format("AFTER") + "unfix dry\nrun 0\n"
                       + show.format("FRESH"))
    text = text.replace("compute pa all peri/unsat/atom\n", "compute pa all peri/unsat/atom\n"
                        "compute epa all pe/atom\ncompute esum all reduce sum c_epa\n")
    p = run_lmp(text, rundir, nprocs=nprocs)
    assert p.returncode == 0, p.stdout[-2000:]
    rows = relax_table(p.stdout)
    assert rows[-1]["converged"] and rows[-1]["broken"] > 0, rows
    vals = {}
    for line in p.stdout.splitlines():
        w = line.split()
        if w and w[0] in ("AFTER", "FRESH"):
            vals[w[0]] = np.array([float(v) for v in w[1:]])
    after, fresh = vals["AFTER"], vals["FRESH"]
    assert np.all(np.abs(fresh) > 0), fresh
    np.testing.assert_allclose(after, fresh, rtol=1e-12)


@pytest.mark.parametrize("nprocs", [1, pytest.param(2, marks=pytest.mark.mpi)])
def test_bonds_broken_inside_a_run_act_no_more(rundir, nprocs):
    """Mode dynamic breaks bonds between the force evaluations of one run, and
    the pair follows them without rebuilding its bond cache.  The forces of
    the last evaluation of the notched bar (its settled state, after bonds
    broke in the same load step) are those that `run 0` computes at the same
    positions and suction with a cache built afresh (the ramp is removed
    first: its setup would advance the load), to the last bit."""
    dump = "write_dump all custom {} id fx fy fz modify format float %.17g\n"
    text = dynamic_bar(relax_steps=4, extra_after=dump.format("last.dump") + "unfix dry\nrun 0\n"
                       + dump.format("fresh.dump"))
    p = run_lmp(text, rundir, nprocs=nprocs)
    assert p.returncode == 0, p.stdout[-2000:]
    rows = relax_table(p.stdout)
    assert rows[-1]["broken"] > 0, rows           # the last load step broke bonds
    last, fresh = read_dump(rundir / "last.dump"), read_dump(rundir / "fresh.dump")
    f_last = np.c_[last["fx"], last["fy"], last["fz"]]
    f_fresh = np.c_[fresh["fx"], fresh["fy"], fresh["fz"]]
    assert np.abs(f_fresh).max() > 0
    np.testing.assert_array_equal(f_last, f_fresh)


HELD_BREAKS = """units micro
boundary m m m
atom_style peri
atom_modify map array
lattice sc 1000.0
region box block -0.5 19.5 -0.5 4.5 -0.5 2.5
create_box 1 box
create_atoms 1 region box
set group all volume 1.0e9
set group all density 1.8
pair_style peri/unsat
pair_coeff 1 1 4.9e4 1.88e4 2100.0
neighbor 300.0 bin
compute pa all peri/unsat/atom
run 0 post no
displace_atoms all random 2.0 2.0 2.0 4711 units box
fix hold all setforce 0.0 0.0 0.0
fix crack all peri/unsat/fracture pair 1 1 energy off stretch 3.5e-3
peri/unsat/relax 1 mode dynamic mass {mass} check 2 every 1 "write_dump all custom out.dump id c_pa[5] c_pa[7] c_pa[8] c_pa[9] c_pa[10] c_pa[11] c_pa[12] c_pa[13] f_PERI_UNSAT_DYNAMICS[1] f_PERI_UNSAT_DYNAMICS[2] f_PERI_UNSAT_DYNAMICS[3] f_PERI_UNSAT_DYNAMICS[4] f_PERI_UNSAT_DYNAMICS[5] f_PERI_UNSAT_DYNAMICS[6] f_PERI_UNSAT_DYNAMICS[7] modify format float %.17g"
"""


@pytest.mark.parametrize("nprocs", [1, pytest.param(2, marks=pytest.mark.mpi)])
@pytest.mark.parametrize("mass", ["adr", "block"])
def test_masses_after_breaks_are_the_bound_of_the_state(rundir, mass, nprocs):
    """After a check that broke bonds, mode dynamic bounds anew only the rows
    whose bonds or partners' families changed (a broken bond's ends and the
    points bonded to them) and keeps the others from the last full bound.
    Every point held (setforce): the state does not move, so the masses'
    bound after the breaks (the fix's per-atom array) must be the full bound
    of compute peri/unsat/atom at that state, row by row and to the last bit;
    a row left out that changed, or a restricted sum that missed a bond,
    differs.  On 2 ranks the losses of ghost points come from their owner."""
    p = run_lmp(HELD_BREAKS.format(mass=mass), rundir, nprocs=nprocs)
    assert p.returncode == 0, p.stdout[-2000:]
    rows = relax_table(p.stdout)
    assert rows[-1]["converged"] and rows[-1]["broken"] > 0, rows
    share = [float(m) for m in re.findall(r"masses after breaks: ([0-9.]+) %", p.stdout)]
    assert share and 0.0 < share[0] < 60.0, share    # a part of the rows, not all
    d = read_dump(rundir / "out.dump")
    assert d["c_pa[5]"].max() > 0.0 and (d["c_pa[5]"] == 0.0).sum() > 20
    full = np.c_[tuple(d[f"c_pa[{c}]"] for c in range(7, 14))]
    kept = np.c_[tuple(d[f"f_PERI_UNSAT_DYNAMICS[{c}]"] for c in range(1, 8))]
    ncols = 7 if mass == "block" else 1
    assert np.all(full[:, 0] > 0.0)
    np.testing.assert_array_equal(kept[:, :ncols], full[:, :ncols])
