"""Relaxation modes side by side on the shipped bar and a 50 mm disc: cost and crack statistics.

    .venv/bin/python benchmarks/relax_modes.py [--scene bar|disc50] [--modes dynamic,newton]
                                               [--seeds 1,2,3] [-o DIR] [-j JOBS] [-p FIELD=V ...]

A name in --modes is a relaxation mode (dynamic, newton, staggered: the scene
as shipped with that `solver.mode`) or a solver preset (fast, balanced,
accurate: the scene with every solver field the preset sets), over the
scene with any `-p` overrides (e.g. `-p solver.ftol=1e-6`).  Runs the
scene once per name and seed (1 rank per run, JOBS at a time,
through the driver's sweep: resumable, DIR keeps the runs; delete DIR for
fresh wall times).  Scenes: `bar` is `inputs/bar.toml` as shipped (2,674
soil points, 250 load steps); `disc50` is `inputs/disc.toml` shrunk to 50 mm
(3,675 points, 200 load steps to 4 MPa).  Prints per run: force evaluations,
the median over the load steps that break no bond ("quiet"), wall time,
broken bonds and the crack statistics from the intact-bond graph (bar:
spans with a through crack, suction of the first through crack, window of
the primary cracks, pieces, opening p90; disc: pieces, cells, T share of the
three-branch junctions, suction of the first crack); then per mode the mean
and the spread (max - min) over the seeds, and the ratio of each mode's
force evaluations and wall time to the first mode's, seed by seed.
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
from pydriver.units import KPA  # noqa: E402

SCENES = {
    "bar": ("bar.toml", {}, [
        ("spans", "through_spans", 1.0), ("first kPa", "first_through_Pa", KPA),
        ("window", "primary_window_Pa", KPA), ("pieces", "final_fragments", 1.0),
        ("p90 um", "final_opening_p90", 1e6)]),
    "disc50": ("disc.toml", {"scene.name": "disc50", "geometry.diameter": 0.05,
                             "geometry.points": 3675}, [
        ("pieces", "final_fragments", 1.0), ("cells", "final_cells", 1.0),
        ("T share", "final_junction_t_share", 1.0),
        ("crack kPa", "suction_first_crack_Pa", KPA)]),
}


MODES = ("dynamic", "newton", "staggered")


def path_params(scene, name):
    """The parameters of one column of runs: a mode or a preset."""
    if name in MODES:
        return {"solver.mode": name}
    if name in PRESETS:
        return scene.preset_params(name)
    raise SystemExit(f"relax_modes.py: --modes {name!r} is neither a mode ({', '.join(MODES)}) "
                     f"nor a preset ({', '.join(PRESETS)})")


def quiet_median(run_dir):
    """Median force evaluations of the load steps that broke no bond."""
    with open(Path(run_dir) / "steps.csv") as fh:
        quiet = [int(r["fevals"]) for r in csv.DictReader(fh) if int(r["broken"]) == 0]
    return float(np.median(quiet)) if quiet else float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", choices=sorted(SCENES), default="bar")
    ap.add_argument("--modes", default="dynamic,newton")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("-o", "--out", default=None)
    ap.add_argument("-j", "--jobs", type=int, default=1)
    ap.add_argument("-p", "--param", action="append", default=[], metavar="FIELD=V")
    args = ap.parse_args(argv)
    toml, over, metrics = SCENES[args.scene]
    over = {**over, **sweep.parse_overrides(args.param)}
    modes = args.modes.split(",")
    seeds = [int(s) for s in args.seeds.split(",")]
    out = args.out or str(ROOT / "sweeps" / f"relax_modes_{args.scene}")
    scene = load(ROOT / "inputs" / toml).with_params({"solver.nprocs": 1, **over})
    names = [(m, s) for m in modes for s in seeds]
    points = [{**path_params(scene, m), "scene.seed": s} for m, s in names]
    runs = sweep.run_points(scene, points, out, jobs=args.jobs)

    cols = ["fevals", "quiet", "wall s", "broken"] + [m[0] for m in metrics]
    rows = {}
    for key, (_sc, res, d) in zip(names, runs):
        vals = [res["force_evaluations"], quiet_median(d), res["wall_time_s"],
                res["bonds_broken"]]
        vals += [np.nan if res.get(k) in (None, "") else float(res[k]) * f
                 for _, k, f in metrics]
        rows[key] = np.array(vals, float)

    print(f"{args.scene}: {len(seeds)} seeds, modes {', '.join(modes)} (1 rank per run)")
    post.seed_table({m: [(s, rows[m, s]) for s in seeds] for m in modes}, cols, "mode", 10)
    base = modes[0]
    for m in modes[1:]:
        fe = [rows[m, s][0] / rows[base, s][0] for s in seeds]
        wt = [rows[m, s][2] / rows[base, s][2] for s in seeds]
        print(f"{m} / {base}: force evaluations " + ", ".join(f"{x:.2f}" for x in fe)
              + "; wall time " + ", ".join(f"{x:.2f}" for x in wt))


if __name__ == "__main__":
    main()
