"""pair_style peri/unsat/omp: the bond loops of peri/unsat split over the
OPENMP package's threads.  Each thread sums the bonds of its own range of
points and keeps what it adds to other points apart; the owner adds those
parts afterwards.  So the forces, energy and virial are those of peri/unsat
with the sums in another order (round-off), the cracks are the same, on one
and two ranks and across a restart, and the style refuses to run without the
package's thread count."""

import numpy as np
import pytest

from builders import (PeriSystem, assert_clean_error, crack_set, irregular_cloud,
                      notched_bar_continuation, notched_bar_input, ranks_and_restart_agree,
                      relax_table, run_lmp)

COEFF = "* * 4.9e7 1.88e7 0.0031 2.0e4 1.5 0.0 1.0"    # SI: E = 50 MPa, van Genuchten sa, n


def evaluate(style, X, V, Y, s, threads=None):
    """Energy, forces, per-atom energy and per-atom virial of one state."""
    S = PeriSystem(X, V, pair_style=style, coeffs=(COEFF,), threads=threads)
    try:
        S.command("compute pe all pe/atom", "compute st all stress/atom NULL",
                  "thermo_style custom step pe press pxy pyz",
                  "thermo_modify format float %.17g")
        S.set_positions(Y)
        S.set_suction(s)
        E, F = S.evaluate()
        pe = np.empty(S.n)
        st = np.empty((S.n, 6))
        pe[S.idx] = S.lmp.numpy.extract_compute("pe", 1, 1)[: S.n]
        st[S.idx] = S.lmp.numpy.extract_compute("st", 1, 2)[: S.n]
        press = [S.lmp.get_thermo(k) for k in ("press", "pxy", "pyz")]
    finally:
        S.close()
    return E, F, pe, st, np.array(press)


@pytest.mark.parametrize("n_side", [2, 9])    # 8 points (a thread may own one), 729 points
def test_threads_give_the_serial_forces_energy_and_virial(n_side):
    """Irregular cloud, displaced, with a different suction at every point:
    two threads against the serial style, to 1e-13 of the largest value."""
    X, V = irregular_cloud(n_side=n_side, spacing=1e-3, jitter=0.3, seed=5)
    rng = np.random.default_rng(3)
    Y = X + rng.normal(0.0, 2e-6, X.shape)
    s = rng.uniform(0.0, 2e5, len(X))
    ref = evaluate("peri/unsat", X, V, Y, s)
    thr = evaluate("peri/unsat/omp", X, V, Y, s, threads=2)
    assert np.abs(ref[1]).max() > 0.0 and np.abs(ref[3]).max() > 0.0
    for a, b in zip(ref, thr):
        a, b = np.asarray(a), np.asarray(b)
        assert np.abs(a - b).max() <= 1e-13 * np.abs(a).max(), np.abs(a - b).max()


def omp_bar(relax_steps=None, extra_after="", dump="out.dump"):
    """The notched bar of test_fracture on peri/unsat/omp with two threads."""
    text = notched_bar_input(relax_steps=relax_steps, extra_after=extra_after, dump=dump)
    return "package omp 2\n" + text.replace("pair_style peri/unsat ", "pair_style peri/unsat/omp ")


def test_threaded_bar_breaks_the_serial_bonds(rundir):
    """The notched bar relaxed with two threads: the broken count of every
    load step and the damage of every point are those of peri/unsat."""
    out = {}
    for name, text in (("serial", notched_bar_input(dump="serial.dump")),
                       ("omp", omp_bar(dump="omp.dump"))):
        p = run_lmp(text, rundir, name=f"in.{name}")
        assert p.returncode == 0, p.stdout[-2000:]
        out[name] = (relax_table(p.stdout), crack_set(rundir / f"{name}.dump"))
    assert "2 OpenMP thread(s)" in p.stdout and "bond loops on 2 threads" in p.stdout
    (t0, d0), (t1, d1) = out["serial"], out["omp"]
    assert t0[-1]["total"] > 0
    assert [r["total"] for r in t0] == [r["total"] for r in t1]
    np.testing.assert_allclose(d1, d0, atol=1e-12)


@pytest.mark.parametrize("mass", ["adr", "block"])
def test_threaded_dynamics_breaks_the_serial_bonds(rundir, mass):
    """Mode dynamic: after a check that broke bonds, the serial style takes
    the stiffness bound of the new masses along in the next force
    evaluation's passes over the bonds, while with two threads the bound runs
    those loops by itself after the evaluation (the same numbers at that
    state, from the same loops).  The notched bar's broken count of every
    load step and the damage of every point agree."""
    relax = "peri/unsat/relax 20\n"
    dyn = f"peri/unsat/relax 20 mode dynamic check 5 mass {mass}\n"
    out = {}
    for name, text in (("serial", notched_bar_input(dump="serial.dump")),
                       ("omp", omp_bar(dump="omp.dump"))):
        assert relax in text
        p = run_lmp(text.replace(relax, dyn), rundir, name=f"in.{name}")
        assert p.returncode == 0, p.stdout[-2000:]
        out[name] = (relax_table(p.stdout), crack_set(rundir / f"{name}.dump"))
    assert "bond loops on 2 threads" in p.stdout
    (t0, d0), (t1, d1) = out["serial"], out["omp"]
    assert t0[-1]["total"] > 0 and all(r["converged"] for r in t0)
    assert [r["total"] for r in t0] == [r["total"] for r in t1]
    np.testing.assert_allclose(d1, d0, atol=1e-12)


@pytest.mark.mpi
def test_threaded_bar_on_two_ranks_and_across_a_restart(rundir, monkeypatch):
    # 2 ranks x 2 threads on 2 cores: threads that spin at a barrier while the
    # other rank holds the core make the run 300x slower; passive threads sleep
    monkeypatch.setenv("OMP_WAIT_POLICY", "PASSIVE")
    cont = notched_bar_continuation().replace("read_restart", "package omp 2\nread_restart")
    ranks_and_restart_agree(rundir, omp_bar, cont, mode_text="bond loops on 2 threads")


def test_omp_style_needs_the_package_thread_count(rundir):
    text = notched_bar_input().replace("pair_style peri/unsat ", "pair_style peri/unsat/omp ")
    p = run_lmp(text, rundir)
    assert_clean_error(p, "pair_style peri/unsat/omp needs the OPENMP package's thread count: "
                          "give 'package omp N' before the first run, or run with '-sf omp -pk "
                          "omp N'")
