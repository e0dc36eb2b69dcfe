"""The disc with the paper's retention curve over three seeds of its point sampling.

    .venv/bin/python benchmarks/disc_seeds.py [-o DIR] [--seeds 2024,2025,2026] [-p FIELD=V ...]

Runs `inputs/disc.toml` with n = 2 and s_c = 2.4e-4 (the disc shipped before
its calibration; the calibrated one over three seeds is disc_calibrated.py),
2 ranks per run, one run at a time, about 7 minutes each, through the
driver's sweep (resumable: DIR keeps the runs; the same
points as `python -m pydriver sweep inputs/disc.toml -p material.vg_n=2 -p
fracture.soil.critical_stretch=2.4e-4 -p output.dump_every=25 -p scene.seed=... -n 2`),
prints force evaluations, wall time, broken bonds, cells, junctions, mean
junction angle, fragments, the localisation share and the suction of the
first crack for each seed with their mean and spread (max - min), and writes
the three final damage maps side by side to doc/figures/disc_seeds.png.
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

# measured with the paper's retention curve (the disc shipped before its
# calibration): n = 2, s_c = 2.4e-4
PAPER_DISC = {"material.vg_n": 2.0, "fracture.soil.critical_stretch": 2.4e-4}
COLUMNS = [("force_evaluations", "fevals", "{:.0f}"), ("wall_time_s", "wall s", "{:.0f}"),
           ("bonds_broken", "broken", "{:.0f}"), ("final_cells", "cells", "{:.0f}"),
           ("final_junctions", "junctions", "{:.0f}"), ("angle", "mean angle", "{:.1f}"),
           ("final_fragments", "fragments", "{:.0f}"), ("final_broken_share90", "share90", "{:.3f}"),
           ("suction_first_crack_Pa", "1st crack kPa", "{:.0f}")]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--out", default=str(ROOT / "sweeps" / "disc_seeds"))
    ap.add_argument("--seeds", default="2024,2025,2026")
    ap.add_argument("--figure", default=str(ROOT / "doc" / "figures" / "disc_seeds.png"))
    ap.add_argument("-p", "--param", action="append", default=[], metavar="FIELD=V",
                    help="a scene field on top of the script's (e.g. solver.mass=adr)")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    scene = load(ROOT / "inputs" / "disc.toml").with_params(
        {**PAPER_DISC, "output.dump_every": 25, **sweep.parse_overrides(args.param)})
    points = [{"scene.seed": s} for s in seeds]
    table, frames = [], []
    for seed, (sc, row, d) in zip(seeds, sweep.run_points(scene, points, args.out, jobs=1)):
        r = dict(row)
        last = list(csv.DictReader(open(d / "metrics.csv")))[-1]
        r["angle"] = float(last["junction_angle_mean"])
        r["suction_first_crack_Pa"] = float(r["suction_first_crack_Pa"]) / 1e3
        table.append((seed, [float(r[k]) for k, _, _ in COLUMNS]))
        files = post.dump_files(d, sc.name)
        ref, fin = post.frame(files[0]), post.frame(files[max(files)])
        frames.append((ref["x"] / 1e6, fin["x"] / 1e6, fin["damage"], seed, r))
    print(f"{'seed':>6} " + " ".join(f"{h:>13}" for _, h, _ in COLUMNS))
    for seed, vals in table:
        print(f"{seed:>6} " + " ".join(f"{f.format(v):>13}" for v, (_, _, f) in zip(vals, COLUMNS)))
    arr = np.array([v for _, v in table])
    print(f"{'mean':>6} " + " ".join(f"{f.format(v):>13}" for v, (_, _, f) in zip(arr.mean(0), COLUMNS)))
    print(f"{'spread':>6} " + " ".join(f"{f.format(v):>13}" for v, (_, _, f) in
                                        zip(arr.max(0) - arr.min(0), COLUMNS)))
    plt = post.pyplot()
    fig, axes = plt.subplots(1, len(frames), figsize=(5.2 * len(frames) + 1, 5), dpi=100,
                             constrained_layout=True, squeeze=False)
    for ax, (X, Y, dmg, seed, r) in zip(axes[0], frames):
        sc = post.disc_panel(ax, X, Y, dmg, scene["output"]["amplification"],
                             f"seed {seed}: {r['final_cells']} cells, {r['bonds_broken']} "
                             "broken bonds")
    fig.colorbar(sc, ax=axes, label="damage", shrink=0.7)
    fig.savefig(args.figure)
    print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
