"""How tight the block masses of mode dynamic are: the largest eigenvalue of
D^-1 K at a state of a shipped input, by power iteration.

    .venv/bin/python benchmarks/block_bound.py [--input inputs/disc.in] [--start 40]
                                               [--iters 60] [--nprocs 2] [--eps 1e-3]

Runs the input's relax command for its first `--start` load steps (on
`--nprocs` ranks, in a scratch copy of inputs/) and writes a restart there.
Then, on one rank in this process, it reads the restart with the input's
set-up (the ramp held at load step `--start`), takes the block bound D_i of
every point from compute peri/unsat/atom (columns 8-13) with the floor the
dynamics adds (1e-3 of the trace; the mean scalar bound for a point without
stiffness, as mode dynamic's `mass block` does), and iterates v <- D^-1 K v
over the soil's degrees of freedom (the container is held), with the products
K v taken as central differences of the forces, -(F(x + eps h v) - F(x - eps h
v)) / (2 eps h) (h: the largest |v_i|, so the largest trial move is eps).
Prints every fifth iteration's Rayleigh quotient (v.Kv)/(v.Dv), which rises
to the largest eigenvalue lambda, and the point where the last iterate is
largest.  The step of `mass block` (M = D / (4 safety^2), dt = 1) is stable
while 4 safety^2 lambda < 4, so safety could go up to 1 / sqrt(lambda).
"""

import argparse
import ctypes
import re
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
from check_cost import RELAX, continuation, lammps  # noqa: E402
from pydriver import open_lammps  # noqa: E402

RAMP = re.compile(r"^(fix\s+\S+\s+\S+\s+suction/ramp\s+\S+\s+\S+\s+\S+)\s*$", re.M)
FLOOR = 1.0e-3    # FixPeriUnsatDynamics::block_masses


def positive(kind, what):
    def parse(text):
        try:
            v = kind(text)
        except ValueError:
            v = None
        if v is None or not v > 0:
            raise argparse.ArgumentTypeError(f"{what} '{text}' must be a positive number")
        return v
    return parse


def make_restart(workdir, text, start, nprocs):
    m = RELAX.search(text)
    keywords = re.sub(r"\s+every\s+.*$", "", m.group(2))    # no dumps
    first = text[:m.start()] + f"peri/unsat/relax {start} {keywords}\nwrite_restart start.restart\n"
    (workdir / "start.in").write_text(first)
    lammps(workdir, "start.in", nprocs)


def held_set_up(text, start):
    """The continuation's set-up (check_cost), the ramp held at load step `start`."""
    setup = continuation(text, 1, 10, "no").split("variable t0 timer")[0]
    if not RAMP.search(setup):
        raise SystemExit("block_bound: the input has no fix suction/ramp with three values")
    return RAMP.sub(lambda r: f"variable k equal {start}\n{r.group(1)} step v_k", setup)


def blocks_of(lmp, nat):
    """D_i with the dynamics' floor and the damage, in the order of atom IDs, and
    which points have no stiffness"""
    lmp.command("compute pu_bound all peri/unsat/atom")
    lmp.command("run 0 post no")
    pa = np.array(lmp.numpy.extract_compute("pu_bound", 1, 2))[:nat].copy()
    ids = np.array(lmp.numpy.extract_atom("id"))[:nat]
    pa = pa[np.argsort(ids)]
    b = pa[:, 7:13]
    D = np.empty((nat, 3, 3))
    D[:, 0, 0], D[:, 1, 1], D[:, 2, 2] = b[:, 0], b[:, 1], b[:, 2]
    D[:, 0, 1] = D[:, 1, 0] = b[:, 3]
    D[:, 0, 2] = D[:, 2, 0] = b[:, 4]
    D[:, 1, 2] = D[:, 2, 1] = b[:, 5]
    kb = pa[:, 6]
    tr = np.trace(D, axis1=1, axis2=2)
    bare = ~((kb > 0) & (tr > 0))
    D[bare] = kb[kb > 0].mean() * np.eye(3)
    tr = np.trace(D, axis1=1, axis2=2)
    D += FLOOR * tr[:, None, None] * np.eye(3)
    return D, pa[:, 4], bare


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--input", default="inputs/disc.in")
    ap.add_argument("--start", type=positive(int, "--start"), default=40)
    ap.add_argument("--iters", type=positive(int, "--iters"), default=60)
    ap.add_argument("--nprocs", type=positive(int, "--nprocs"), default=2)
    ap.add_argument("--eps", type=positive(float, "--eps"), default=1.0e-3)
    args = ap.parse_args()
    src = (ROOT / args.input).resolve()
    text = src.read_text()
    if not RELAX.search(text):
        raise SystemExit(f"block_bound: {args.input} has no peri/unsat/relax command")

    with tempfile.TemporaryDirectory(prefix="block_bound.") as tmp:
        work = Path(tmp)
        for f in src.parent.iterdir():
            if f.is_file():
                shutil.copy(f, work / f.name)
        print(f"# {args.input}: {args.start} load steps on {args.nprocs} rank(s), then "
              f"{args.iters} power iterations on 1 rank", flush=True)
        make_restart(work, text, args.start, args.nprocs)
        setup = held_set_up(text, args.start).replace("read_restart start.restart",
                                                      f"read_restart {work / 'start.restart'}")
        lmp = open_lammps()
        try:
            for line in setup.splitlines():
                lmp.command(line)
            nat = lmp.get_natoms()
            types = np.array(lmp.gather_atoms("type", 0, 1))
            ids = np.array(lmp.gather_atoms("id", 0, 1))
            D, damage, bare = blocks_of(lmp, nat)
            x0 = np.ctypeslib.as_array(lmp.gather_atoms("x", 1, 3)).reshape(-1, 3).copy()
            free = types == 1
            Dinv = np.linalg.inv(D[free])

            def forces(x):
                buf = np.ascontiguousarray(x.ravel())
                lmp.scatter_atoms("x", 1, 3, buf.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
                lmp.command("run 0 post no")
                return np.ctypeslib.as_array(lmp.gather_atoms("f", 1, 3)).reshape(-1, 3).copy()

            print(f"# {int(free.sum())} soil points; {int((bare & free).sum())} of them without "
                  f"stiffness take the mean scalar bound", flush=True)
            print(f"{'iteration':>9} {'Rayleigh quotient':>18}")
            v = np.random.default_rng(1).standard_normal((int(free.sum()), 3))
            lam = 0.0
            for it in range(args.iters):
                v /= np.abs(v).max()
                step = np.zeros_like(x0)
                step[free] = args.eps * v
                Kv = -(forces(x0 + step) - forces(x0 - step))[free] / (2.0 * args.eps)
                lam = float((v * Kv).sum() / (v * np.einsum("nij,nj->ni", D[free], v)).sum())
                if it % 5 == 4 or it == args.iters - 1:
                    print(f"{it + 1:>9} {lam:>18.4f}", flush=True)
                v = np.einsum("nij,nj->ni", Dinv, Kv)
            forces(x0)
            top = np.flatnonzero(free)[np.argmax(np.linalg.norm(v, axis=1))]
        finally:
            lmp.close()
    print(f"largest eigenvalue of D^-1 K: {lam:.4f} (from below); largest at atom {ids[top]}, "
          f"damage {damage[top]:.3f}; stable up to safety {1.0 / np.sqrt(lam):.3f}")


if __name__ == "__main__":
    main()
