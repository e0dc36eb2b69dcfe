"""The 50 mm calibrated disc: mode dynamic (the shipped path) against an equilibrium path, over seeds.

    .venv/bin/python benchmarks/disc50_paths.py [-o DIR] [--seeds 2024,2025,2026] [-j JOBS]
                                               [--paths dynamic,newton1,staggered1]
                                               [-p FIELD=V ...]

Runs `inputs/disc.toml` shrunk to 50 mm (3,675 points, bonded base, 1 rank
per run) from 0 to 2 MPa in the shipped load steps of 20 kPa (100 steps,
dstress 2 kPa), once per seed and path, through the driver's sweep
(resumable: DIR keeps the runs), with any `-p` overrides on top of every path:

- dynamic: damped dynamics with scalar masses (`solver.mass = "adr"`), bonds
  checked every 10 steps during the relaxation, all past their criterion at
  once;
- block: the same with block masses (`solver.mass = "block"`); with `-p
  solver.check=5` the shipped disc's solver (its tables at check 10 were made
  before the disc checked every 5 steps);
- newton1: an equilibrium path: mode newton with `fracture.sequential = 1`,
  each load step relaxed to equilibrium (Newton-Krylov), then every bond past
  its criterion broken at once and the state relaxed again, until an
  equilibrium breaks none: bonds break only at equilibria;
- staggered1: the same equilibrium path relaxed by the minimizer (mode
  staggered): the same broken bonds up to the relaxations' tolerance.
  (With the shipped band of 0.05 a pass breaks a few bonds: on this disc the
  load step at 640 kPa hit the cap of 1,000 passes, 55,388 force evaluations,
  and the next one needed more.)
- a solver preset's name (fast, balanced, accurate): the disc with every
  solver field the preset sets.  `fast` is the dynamic path above (the
  shipped disc's solver is `fast`'s with block masses); `accurate` keeps the
  band of 0.05, so it is the staggered path whose cost the previous item
  gives.

Prints per run the crack statistics of the speed issue's item 3: the suction
of the first break (of any bond), the network onset (the first dump whose
crack image has at least 2 cells), pieces of the intact-bond graph and cells
of the image at 1, 1.5 and 2 MPa, the T share of three-branch junctions and
the broken bonds at 2 MPa, with force evaluations and wall time; then per
path the mean and the seed spread (max - min), and the difference of each
path's means from the first path's, beside the larger of the two spreads.  Writes the final damage maps
(rows: paths, columns: seeds) to doc/figures/disc50_paths.png.
"""

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from pydriver import post, sweep  # noqa: E402
from pydriver.scene import PRESETS, load  # noqa: E402

SMALL = {"scene.name": "disc50", "geometry.diameter": 0.05, "geometry.points": 3675,
         "solver.nprocs": 1, "loading.suction_end": 2e6, "loading.steps": 100,
         "output.map_steps": [25, 50, 75, 100]}
PATHS = {"dynamic": {"solver.mass": "adr", "solver.check": 10},
         "block": {"solver.mass": "block", "solver.check": 10},
         "newton1": {"solver.mode": "newton", "fracture.sequential": 1.0},
         "staggered1": {"solver.mode": "staggered", "fracture.sequential": 1.0}}
AT_MPA = (1.0, 1.5, 2.0)
COLUMNS = (["fevals", "wall s", "1st break kPa", "onset MPa"]
           + [f"pieces {a:g}" for a in AT_MPA] + [f"cells {a:g}" for a in AT_MPA]
           + ["T share 2", "broken 2"])


def row_of(res, metrics):
    by_s = {round(float(m["suction_Pa"]) / 1e6, 6): m for m in metrics}
    onset = next((float(m["suction_Pa"]) / 1e6 for m in metrics if int(m["cells"]) >= 2),
                 np.nan)
    last = by_s.get(2.0, metrics[-1])
    t = last["junction_t_share"]
    first = res["suction_first_break_Pa"]
    return ([float(res["force_evaluations"]), float(res["wall_time_s"]),
             float(first) / 1e3 if first is not None else np.nan, onset]
            + [float(by_s[a]["fragments"]) if a in by_s else np.nan for a in AT_MPA]
            + [float(by_s[a]["cells"]) if a in by_s else np.nan for a in AT_MPA]
            + [float(t) if t else np.nan, float(last["bonds_broken"])])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--out", default=str(ROOT / "sweeps" / "disc50_paths"))
    ap.add_argument("--seeds", default="2024,2025,2026")
    ap.add_argument("-j", "--jobs", type=int, default=1)
    ap.add_argument("--paths", default=",".join(PATHS))
    ap.add_argument("--figure", default=str(ROOT / "doc" / "figures" / "disc50_paths.png"))
    ap.add_argument("-p", "--param", action="append", default=[], metavar="FIELD=V")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    overrides = sweep.parse_overrides(args.param)
    scene = load(ROOT / "inputs" / "disc.toml").with_params({**SMALL, **overrides})
    names = args.paths.split(",")
    unknown = [k for k in names if k not in PATHS and k not in PRESETS]
    if unknown:
        raise SystemExit(f"disc50_paths.py: --paths {','.join(unknown)}: each must be a path "
                         f"({', '.join(PATHS)}) or a preset ({', '.join(PRESETS)})")
    paths = {k: PATHS[k] if k in PATHS else scene.preset_params(k) for k in names}
    # the overrides over each path's own fields too (-p solver.check=5 on the
    # paths that pin check 10)
    points = [{**p, **overrides, "scene.seed": s} for p in paths.values() for s in seeds]
    runs = sweep.run_points(scene, points, args.out, jobs=args.jobs)
    table, frames = {}, []
    for k, (sc, res, d) in enumerate(runs):
        name, seed = list(paths)[k // len(seeds)], seeds[k % len(seeds)]
        metrics = list(csv.DictReader(open(d / "metrics.csv")))
        table.setdefault(name, []).append((seed, row_of(res, metrics)))
        files = post.dump_files(d, sc.name)
        ref, fin = post.frame(files[0]), post.frame(files[max(files)])
        frames.append((name, seed, ref["x"] / 1e6, fin["x"] / 1e6, fin["damage"], res))
    w = 10
    stats = post.seed_table(table, COLUMNS, "path", 11, w)
    names = list(stats)
    for a, b in zip(names[:1] * (len(names) - 1), names[1:]):
        (ma, sa), (mb, sb) = stats[a], stats[b]
        print(f"{a + ' - ' + b:>17} " + " ".join(f"{x:>{w}.4g}" for x in ma - mb))
        print(f"{'larger spread':>17} " + " ".join(f"{x:>{w}.4g}" for x in np.maximum(sa, sb)))
    post.disc_grid(args.figure, [(X, Y, dmg, f"{name}, seed {seed}: {res['final_fragments']} "
                                      f"pieces, {res['final_cells']} cells at 2 MPa")
                                 for name, seed, X, Y, dmg, res in frames],
                   len(paths), scene["output"]["amplification"])
    print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
