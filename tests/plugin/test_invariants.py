"""Test 6: newton_pair on/off, 1 vs 2 MPI ranks, atom migration and
write_restart/read_restart give the same forces and states."""

import re

import numpy as np
import pytest

from builders import (PeriSystem, dump_columns, irregular_cloud, peri_head, read_dump, run_lmp,
                         write_data)

K, G, DELTA = 4.9e7, 1.88e7, 2.6e-3


def test_newton_on_off_identical():
    X, V = irregular_cloud(n_side=5, seed=3)
    rng = np.random.default_rng(2)
    Y = X + rng.normal(0, 5e-6, X.shape)
    out = []
    for newton in ("on", "off"):
        sysm = PeriSystem(X, V, coeffs=(f"* * {K} {G} {DELTA}",), newton=newton)
        sysm.evaluate()
        sysm.set_positions(Y)
        sysm.set_suction(80e3)
        out.append(sysm.evaluate())
        sysm.close()
    assert out[0][0] == out[1][0]
    assert np.array_equal(out[0][1], out[1][1])


HEAD = peri_head("{K} {G} {DELTA}") + """compute pa all peri/unsat/atom
thermo_style custom step pe press fnorm
thermo_modify format float %.17g
"""

DUMP = "write_dump all custom {name} id x y z fx fy fz c_pa[1] c_pa[4] modify format float %.17g\n"


@pytest.fixture
def cloud_dir(rundir):
    X, V = irregular_cloud(n_side=8, seed=9)   # 512 points
    write_data(rundir / "points.data", X, V)
    write_data(rundir / "points_um.data", X * 1e6, V * 1e18, margin=1e3)
    return rundir


def forces_input(extra=""):
    return (HEAD.format(K=K, G=G, DELTA=DELTA) + "run 0\n"
            "displace_atoms all random 4e-6 4e-6 4e-6 4321 units box\n"
            "fix ramp all suction/ramp 0 90e3 3 step v_k\nvariable k equal 2\n" + extra +
            "run 0\n" + DUMP.format(name="state.dump"))


@pytest.mark.mpi
def test_one_vs_two_ranks_forces(cloud_dir):
    res = {}
    for n in (1, 2):
        p = run_lmp(forces_input(), cloud_dir, nprocs=n)
        assert p.returncode == 0, p.stdout[-3000:]
        res[n] = read_dump(cloud_dir / "state.dump")
    F1 = np.c_[res[1]["fx"], res[1]["fy"], res[1]["fz"]]
    F2 = np.c_[res[2]["fx"], res[2]["fy"], res[2]["fz"]]
    assert np.abs(F1).max() > 0
    assert np.abs(F1 - F2).max() <= 1e-12 * np.abs(F1).max()
    assert np.allclose(res[1]["c_pa[1]"], 60e3) and np.allclose(res[2]["c_pa[1]"], 60e3)


@pytest.mark.mpi
def test_migration_between_ranks(cloud_dir):
    """Move the sub-domain boundary so atoms (and their bonds) change rank."""
    base = run_lmp(forces_input(), cloud_dir, nprocs=2)
    assert base.returncode == 0, base.stdout[-3000:]
    ref = read_dump(cloud_dir / "state.dump")
    moved = run_lmp(forces_input("balance 1.0 x 0.2\n"), cloud_dir, nprocs=2)
    assert moved.returncode == 0, moved.stdout[-3000:]
    assert re.search(r"Nlocal:\s+256 ave\s+(\d+) max\s+(\d+) min", moved.stdout)
    got = read_dump(cloud_dir / "state.dump")
    for c in ("fx", "fy", "fz"):
        assert np.abs(ref[c] - got[c]).max() <= 1e-12 * np.abs(ref[c]).max()


@pytest.mark.mpi
def test_minimize_one_vs_two_ranks(cloud_dir):
    head = HEAD.format(K=4.9e4, G=1.88e4, DELTA=2600).replace("units si", "units micro")
    text = (head.replace("points.data", "points_um.data") +
            "fix ramp all suction/ramp 500 500 1\nmin_modify dmax 10 line quadratic\n"
            "minimize 0 1e-6 5000 50000\n" + DUMP.format(name="min.dump"))
    pos = {n: dump_columns(text, cloud_dir, "min.dump", ("x", "y", "z"), nprocs=n) for n in (1, 2)}
    X = np.loadtxt(cloud_dir / "points_um.data", skiprows=11)[:, 4:7]
    u1 = pos[1] - X
    assert np.abs(u1).max() > 0.1
    assert np.abs(pos[1] - pos[2]).max() <= 1e-6 * np.abs(u1).max()


def test_restart_keeps_bonds_suction_and_load_step(cloud_dir):
    first = forces_input() + "write_restart state.restart\n"
    p = run_lmp(first, cloud_dir)
    assert p.returncode == 0, p.stdout[-3000:]
    ref = read_dump(cloud_dir / "state.dump")
    # no suction fix in the second input: suction must come from the restart file
    second = ("read_restart state.restart\ncompute pa all peri/unsat/atom\n"
              "thermo_style custom step pe\nrun 0\n" + DUMP.format(name="again.dump"))
    p2 = run_lmp(second, cloud_dir, name="in.restart")
    assert p2.returncode == 0, p2.stdout[-3000:]
    assert "built bond families" not in p2.stdout      # families read, not rebuilt
    got = read_dump(cloud_dir / "again.dump")
    for c in ("x", "fx", "fy", "fz", "c_pa[1]", "c_pa[4]"):
        assert np.abs(ref[c] - got[c]).max() <= 1e-12 * max(np.abs(ref[c]).max(), 1e-300), c


def test_restart_continues_ramp(cloud_dir):
    a = (HEAD.format(K=K, G=G, DELTA=DELTA) + "fix ramp all suction/ramp 0 100e3 10\n"
         "thermo_style custom step f_ramp[1] f_ramp[2]\nrun 0\nrun 0\nrun 0\n"
         "write_restart ramp.restart\n")
    p = run_lmp(a, cloud_dir)
    assert p.returncode == 0, p.stdout[-3000:]
    b = ("read_restart ramp.restart\nfix ramp all suction/ramp 0 100e3 10\n"
         "thermo_style custom step f_ramp[1] f_ramp[2]\nrun 0\n")
    p2 = run_lmp(b, cloud_dir, name="in.b")
    assert p2.returncode == 0, p2.stdout[-3000:]
    rows = re.findall(r"^\s+0\s+(\S+)\s+(\S+)\s*$", p2.stdout, re.M)
    assert rows and float(rows[-1][0]) == 3 and float(rows[-1][1]) == pytest.approx(30e3)


@pytest.mark.parametrize("eps,s", [(-2e-4, 0.0), (1e-4, 60e3)])
def test_periodic_homogeneous_strain_pressure(rundir, eps, s):
    """Periodic lattice under uniform strain eps: forces vanish by symmetry and the
    virial pressure is the closed form P = -(3 K eps + S_r(s) s)/(1 + eps)^2."""
    from refmodel import van_genuchten
    a = 1e-3
    text = f"""units si
boundary p p p
atom_style peri
atom_modify map array
lattice sc {a}
region box block 0 8 0 8 0 8
create_box 1 box
create_atoms 1 region box
set group all volume {a**3}
pair_style peri/unsat
pair_coeff * * {K} {G} {3.015 * a}
fix ramp all suction/ramp {s} {s} 1
thermo_style custom step press pxx pyy pzz pxy fnorm
thermo_modify format float %.15g
run 0
change_box all x scale {1 + eps} y scale {1 + eps} z scale {1 + eps} remap
run 0
"""
    p = run_lmp(text, rundir)
    assert p.returncode == 0, p.stdout[-2000:]
    rows = re.findall(r"^\s+0\s+(\S+)\s+(\S+)\s+(\S+)\s+(\S+)\s+(\S+)\s+(\S+)\s*$", p.stdout, re.M)
    press, pxx, pyy, pzz, pxy, fnorm = map(float, rows[-1])
    expect = -(3 * K * eps + van_genuchten(s) * s) / (1 + eps) ** 2
    assert press == pytest.approx(expect, rel=1e-9)
    assert pxx == pytest.approx(expect, rel=1e-9) and pzz == pytest.approx(expect, rel=1e-9)
    assert abs(pxy) < 1e-9 * abs(expect)
    assert fnorm < 1e-9 * abs(expect) * a**2


def test_forces_without_energy_are_those_with_energy():
    """The force pass has a loop of its own for the evaluations that need
    neither energy nor virial (most steps of a run).  `run 2` without an
    integrator evaluates one state three times: the set-up and the last step
    with energy and virial (thermo), step 1 without; a callback after the pair
    (fix external) keeps each step's forces, which must be the same to the
    last bit, under suction and with broken bonds."""
    X, V = irregular_cloud(n_side=6, seed=8)
    rng = np.random.default_rng(4)
    Y = X + rng.normal(0, 2e-5, X.shape)
    sysm = PeriSystem(X, V, coeffs=(f"* * {K} {G} {DELTA}",))
    sysm.command("fix crack all peri/unsat/fracture pair 1 1 stretch 0.01")
    sysm.evaluate()
    sysm.set_positions(Y)
    sysm.set_suction(80e3)
    sysm.command("peri/unsat/relax 0 mode single ftol 1e30")   # break the bonds past 1 %
    assert sysm.lmp.extract_fix("crack", 0, 1, 0) > 0
    frames = {}
    lmp = sysm.lmp

    def keep(caller, step, nlocal, tag, x, fext):
        fext[:] = 0.0
        order = np.argsort(tag[:nlocal])
        frames[step] = np.array(lmp.numpy.extract_atom("f")[:nlocal])[order]

    sysm.command("fix ext all external pf/callback 1 1")
    lmp.set_fix_external_callback("ext", keep, None)
    step0 = int(lmp.get_thermo("step"))
    sysm.command("run 2")
    sysm.close()
    steps = sorted(frames)
    assert steps == [step0, step0 + 1, step0 + 2]
    F0 = frames[steps[0]]
    assert np.abs(F0).max() > 0.0
    assert np.array_equal(frames[steps[1]], F0)
    assert np.array_equal(frames[steps[2]], F0)
