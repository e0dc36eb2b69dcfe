"""What the held container costs: a scene run with and without `frozen 2*4`.

    .venv/bin/python benchmarks/frozen_container.py [--scenes bar,disc50] [--steps N] [-n RANKS]
                                                   [-p FIELD=V ...]

Writes each scene's inputs with the driver, runs LAMMPS twice in the same
command (the driver's input, and the same input with `frozen 2*4` removed
from the pair style: every container-container bond computed and thrown away
by setforce), and prints per scene: points (soil, container), bonds in all and
between two container points (counted here from the reference positions),
force evaluations, broken bonds and wall time of each run, and the ratio.
`--steps N` stops each run after N load steps (the ramp keeps its own step
count, so the loads are the scene's); the two runs must give the same
evaluations and broken bonds (the keyword changes no free point's motion).
"""

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from pydriver import geometry, inputs, lammps_env, lmp_command, relax_table, sweep  # noqa: E402
from pydriver.scene import load  # noqa: E402

SCENES = {
    "bar": ("inputs/bar.toml", {}),
    "disc50": ("inputs/disc.toml", {"scene.name": "disc50", "geometry.diameter": 0.05,
                                    "geometry.points": 3675}),
}


def container_bonds(scene):
    g = geometry.build(scene)
    if not inputs.uses_contact(scene, g):
        keep = g.types != geometry.BED
        g = geometry.Geometry(g.X[keep], g.V[keep], g.types[keep], g.box, g.info)
    pairs = np.array(sorted(cKDTree(g.X).query_pairs(scene["material"]["horizon"])))
    held = g.types != geometry.SOIL
    return len(pairs), int(np.sum(held[pairs[:, 0]] & held[pairs[:, 1]])), \
        int((~held).sum()), int(held.sum())


def run(d, nprocs):
    t0 = time.perf_counter()
    p = subprocess.run(lmp_command(nprocs) + ["-in", next(d.glob("*.in")).name, "-nocite",
                                              "-log", "log.lammps"],
                       cwd=d, env=lammps_env(), capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"{d}: LAMMPS failed:\n{p.stdout[-2000:]}")
    rows = relax_table.read(p.stdout, str(d / "log.lammps"))
    return sum(r["fevals"] for r in rows), rows[-1]["total"], wall, len(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", default="bar,disc50")
    ap.add_argument("--steps", type=int, default=0, help="load steps to run (0 = all)")
    ap.add_argument("-n", "--nprocs", type=int, default=1)
    ap.add_argument("-p", "--param", action="append", default=[], metavar="FIELD=V",
                    help="a scene field on top of every scene's (e.g. solver.mass=adr)")
    a = ap.parse_args(argv)
    over = sweep.parse_overrides(a.param)
    print("| scene | soil / container points | bonds | container-container | load steps "
          "| force evaluations | broken | wall s, all bonds | wall s, frozen | ratio |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in a.scenes.split(","):
        path, params = SCENES[name]
        scene = load(ROOT / path).with_params({**params, **over})
        nb, ncc, ns, nc = container_bonds(scene)
        res = {}
        with tempfile.TemporaryDirectory() as tmp:
            for frozen in (False, True):
                d = Path(tmp) / ("frozen" if frozen else "all")
                inputs.write(scene, d)
                f = d / f"{scene.name}.in"
                text = f.read_text()
                if not frozen:
                    text = text.replace(" frozen 2*4", "")
                if a.steps:
                    text = re.sub(r"^peri/unsat/relax \d+ ", f"peri/unsat/relax {a.steps} ", text,
                                  flags=re.M)
                f.write_text(text)
                res[frozen] = run(d, a.nprocs)
        (e0, b0, w0, n0), (e1, b1, w1, n1) = res[False], res[True]
        same = "" if (e0, b0) == (e1, b1) else f" (differ: {e0}/{b0} vs {e1}/{b1})"
        print(f"| {name} | {ns} / {nc} | {nb} | {ncc} ({ncc / nb:.0%}) | {n1} | {e1}{same} | "
              f"{b1} | {w0:.1f} | {w1:.1f} | {w1 / w0:.2f} |", flush=True)


if __name__ == "__main__":
    main()
