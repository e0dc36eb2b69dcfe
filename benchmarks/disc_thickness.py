"""The 50 mm calibrated disc at several layer thicknesses: does the crack network coarsen as the layer thickens?

    .venv/bin/python benchmarks/disc_thickness.py [-o DIR] [--thickness 4,8] [--seeds 2024,2025,2026]
                                                  [-j JOBS] [--figure PNG] [-p FIELD=V ...]

Runs `inputs/disc.toml` shrunk to 50 mm (bonded base, 1 rank per run, the
shipped mode dynamic) from 0 to 2 MPa in the shipped load steps of 20 kPa,
once per thickness (mm) and seed, through the driver's sweep (resumable: DIR
keeps the runs).  The point count follows the thickness (3,675 points at
4 mm, the spacing and the horizon of 3 mm stay), nothing else changes: no
parameter is fitted to the thicker layers.

Laboratory layers crack into fewer and larger cells as they thicken, with a
shorter total crack length and wider cracks (Corte and Higashi 1960;
Tang et al. 2008; doc/validation.md quotes them).  Prints per run, at 2 MPa:
pieces of the intact-bond graph (no threshold), cells of the crack image, the
mean cell area (mm^2), the total length of the image's crack skeleton (mm),
the 90th percentile of the broken bonds' openings (um), and at 1 and 1.5 MPa
the pieces; then per thickness the mean and the spread (max - min) over the
seeds.  Draws the final damage (rows: thicknesses, columns: seeds).
"""

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from pydriver import post, sweep  # noqa: E402
from pydriver.scene import load  # noqa: E402

BASE = {"scene.name": "disc50t", "geometry.diameter": 0.05, "solver.nprocs": 1,
        "loading.suction_end": 2e6, "loading.steps": 100, "output.map_steps": [25, 50, 75, 100]}
POINTS_PER_MM = 3675 / 4.0
COLUMNS = ["fevals", "wall s", "broken", "pieces 1", "pieces 1.5", "pieces 2", "cells 2",
           "cell mm2", "length mm", "p90 um"]


def row_of(res, metrics):
    by_s = {round(float(m["suction_Pa"]) / 1e6, 6): m for m in metrics}
    last = by_s.get(2.0, metrics[-1])
    pieces = [float(by_s[a]["fragments"]) if a in by_s else np.nan for a in (1.0, 1.5)]
    return ([float(res["force_evaluations"]), float(res["wall_time_s"]),
             float(last["bonds_broken"])] + pieces
            + [float(last["fragments"]), float(last["cells"]),
               float(last["mean_cell_area"] or "nan") * 1e6,
               float(last["skeleton_length"]) * 1e3, float(last["opening_p90"]) * 1e6])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--out", default=str(ROOT / "sweeps" / "disc_thickness"))
    ap.add_argument("--thickness", default="4,8", help="layer thicknesses (mm)")
    ap.add_argument("--seeds", default="2024,2025,2026")
    ap.add_argument("-j", "--jobs", type=int, default=1)
    ap.add_argument("--figure", default=str(ROOT / "doc" / "figures" / "disc50_thickness.png"))
    ap.add_argument("-p", "--param", action="append", default=[], metavar="FIELD=V",
                    help="a scene field on top of the script's (e.g. solver.mass=adr)")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    thick = [float(t) for t in args.thickness.split(",")]
    if not all(t > 0.0 for t in thick):
        raise SystemExit(f"disc_thickness: --thickness {args.thickness}: every thickness (mm) "
                         "must be positive")
    scene = load(ROOT / "inputs" / "disc.toml").with_params(
        {**BASE, **sweep.parse_overrides(args.param)})
    points = [{"geometry.thickness": t * 1e-3, "geometry.points": round(POINTS_PER_MM * t),
               "scene.seed": s} for t in thick for s in seeds]
    runs = sweep.run_points(scene, points, args.out, jobs=args.jobs)
    table, frames = {}, []
    for k, (sc, res, d) in enumerate(runs):
        t, seed = thick[k // len(seeds)], seeds[k % len(seeds)]
        metrics = list(csv.DictReader(open(d / "metrics.csv")))
        table.setdefault(t, []).append((seed, row_of(res, metrics)))
        files = post.dump_files(d, sc.name)
        ref, fin = post.frame(files[0]), post.frame(files[max(files)])
        frames.append((t, seed, ref["x"] / 1e6, fin["x"] / 1e6, fin["damage"], res))
    post.seed_table({f"{t:g}": rows for t, rows in table.items()}, COLUMNS, "mm", 5)
    post.disc_grid(args.figure, [(X, Y, dmg, f"{t:g} mm, seed {seed}: {res['final_fragments']} "
                                      f"pieces, {res['final_cells']} cells at 2 MPa")
                                 for t, seed, X, Y, dmg, res in frames],
                   len(thick), scene["output"]["amplification"])
    print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
