"""The calibrated disc on a 50 mm disc over three seeds, bonded and frictional base.

    .venv/bin/python benchmarks/disc_calibrated.py [-o DIR] [--seeds 2024,2025,2026] [-j JOBS]

Runs `inputs/disc.toml` (retention n = 1.5, critical stretch 1.9e-3, 0 -> 4 MPa
in 200 steps, dumps every 0.1 MPa) on a 50 mm disc of 3,675 points (1 rank
per run), for each seed with the shipped bonded base and with a frictional
base (cohesion 30 kPa, normal adhesion, stiffnesses G / spacing), through the
driver's sweep (resumable: DIR keeps the runs).  Prints per run: force
evaluations, wall time, broken bonds, the network onset (the first dump whose
crack image divides the disc into at least 2 cells), the cells at 1, 1.5, 2
and 4 MPa, junctions and their mean angle, fragments, band factor and the 90th
percentile opening; the mean and spread (max - min) per base; and writes the
final damage maps (rows: bases, columns: seeds) to
doc/figures/disc50_calibrated.png and the growth of the network (cells and
broken bonds against suction, every run) to doc/figures/disc50_stages.png.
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

SMALL = {"scene.name": "disc50", "geometry.diameter": 0.05, "geometry.points": 3675,
         "solver.nprocs": 1}
BASES = {"bonded": {},
         "frictional": {"container.base": "frictional", "container.base_cohesion": 30e3,
                        "container.base_normal_stiffness": 5.77e9}}
AT_MPA = (1.0, 1.5, 2.0, 4.0)    # suctions whose dumps give the cells columns
COLUMNS = (["fevals", "wall s", "broken", "onset MPa"] + [f"cells {a:g}" for a in AT_MPA]
           + ["junctions", "angle", "T share", "pieces 1.5", "fragments", "band", "open90 um"])


def row_of(res, metrics):
    by_s = {round(float(m["suction_Pa"]) / 1e6, 6): m for m in metrics}
    onset = next((float(m["suction_Pa"]) / 1e6 for m in metrics if int(m["cells"]) >= 2),
                 np.nan)
    last = metrics[-1]
    angle = float(last["junction_angle_mean"]) if last["junction_angle_mean"] else np.nan
    return ([float(res["force_evaluations"]), float(res["wall_time_s"]),
             float(res["bonds_broken"]), onset]
            + [float(by_s[a]["cells"]) if a in by_s else np.nan for a in AT_MPA]
            + [float(last["junctions"]), angle,
               float(last["junction_t_share"]) if last["junction_t_share"] else np.nan,
               float(by_s[1.5]["fragments"]) if 1.5 in by_s else np.nan,
               float(last["fragments"]),
               float(last["band_factor"] or np.nan), float(last["opening_p90"]) * 1e6])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--out", default=str(ROOT / "sweeps" / "disc_calibrated"))
    ap.add_argument("--seeds", default="2024,2025,2026")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--figure", default=str(ROOT / "doc" / "figures" / "disc50_calibrated.png"))
    ap.add_argument("--smoke", action="store_true",
                    help="a 20 mm disc of 400 points in 40 steps (the test suite's smoke run)")
    ap.add_argument("--bases", default=",".join(BASES), help="which bases (bonded, frictional)")
    ap.add_argument("-p", "--param", action="append", default=[], metavar="FIELD=V",
                    help="a scene field on top of the 50 mm disc (repeatable)")
    args = ap.parse_args(argv)
    bases = {k: BASES[k] for k in args.bases.split(",")}
    seeds = [int(s) for s in args.seeds.split(",")]
    small = dict(SMALL)
    if args.smoke:
        small.update({"geometry.diameter": 0.02, "geometry.points": 400, "loading.steps": 40,
                      "output.map_steps": [40]})
    small.update(sweep.parse_overrides(args.param))
    scene = load(ROOT / "inputs" / "disc.toml").with_params(small)
    points = [{**b, "scene.seed": s} for b in bases.values() for s in seeds]
    runs = sweep.run_points(scene, points, args.out, jobs=args.jobs)
    table, frames, curves = [], [], []
    for (name, _), chunk in zip(bases.items(), (runs[i:i + len(seeds)]
                                                for i in range(0, len(runs), len(seeds)))):
        for seed, (sc, res, d) in zip(seeds, chunk):
            metrics = list(csv.DictReader(open(d / "metrics.csv")))
            table.append((name, seed, row_of(res, metrics)))
            files = post.dump_files(d, sc.name)
            ref, fin = post.frame(files[0]), post.frame(files[max(files)])
            frames.append((name, seed, ref["x"] / 1e6, fin["x"] / 1e6, fin["damage"], res))
            curves.append((name, seed, [float(m["suction_Pa"]) / 1e6 for m in metrics],
                           [float(m["cells"]) for m in metrics],
                           [float(m["bonds_broken"]) for m in metrics]))
    w = 10
    print(f"{'base':>10} {'seed':>5} " + " ".join(f"{h:>{w}}" for h in COLUMNS))
    for name in bases:
        rows = [v for n, _, v in table if n == name]
        for n, seed, v in table:
            if n == name:
                print(f"{n:>10} {seed:>5} " + " ".join(f"{x:>{w}.4g}" for x in v))
        arr = np.array(rows)
        print(f"{name:>10} {'mean':>5} " + " ".join(f"{x:>{w}.4g}" for x in np.nanmean(arr, 0)))
        print(f"{name:>10} {'sprd':>5} " + " ".join(
            f"{x:>{w}.4g}" for x in np.nanmax(arr, 0) - np.nanmin(arr, 0)))
    plt = post.pyplot()
    fig, axes = plt.subplots(len(bases), len(seeds), figsize=(4.2 * len(seeds) + 1, 4 * len(bases)),
                             dpi=100, constrained_layout=True, squeeze=False)
    for ax, (name, seed, X, Y, dmg, res) in zip(axes.ravel(), frames):
        sc = post.disc_panel(ax, X, Y, dmg, scene["output"]["amplification"],
                             f"{name}, seed {seed}: {res['final_cells']} cells at 4 MPa")
    fig.colorbar(sc, ax=axes, label="damage", shrink=0.7)
    fig.savefig(args.figure)
    print(f"wrote {args.figure}")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4), dpi=100, constrained_layout=True)
    for (name, seed, s_mpa, cells, broken), ls in zip(curves, ["-"] * len(seeds)
                                                      + ["--"] * len(seeds)):
        a1.plot(s_mpa, cells, ls, label=f"{name}, seed {seed}")
        a2.plot(s_mpa, broken, ls, label=f"{name}, seed {seed}")
    a1.set_xlabel("suction (MPa)")
    a1.set_ylabel("cells (crack image)")
    a2.set_xlabel("suction (MPa)")
    a2.set_ylabel("broken bonds (all types)")
    a1.legend(fontsize=8)
    stages = Path(args.figure).with_name(Path(args.figure).name.replace("calibrated", "stages"))
    fig.savefig(stages)
    print(f"wrote {stages}")


if __name__ == "__main__":
    main()
