"""The bar scene over seeds of its strength scatter: where and when its cracks appear.

    .venv/bin/python benchmarks/bar_calibrated.py [-o DIR] [--seeds 1,2,3] [-j JOBS] [-p FIELD=V ...]

Runs `inputs/bar.toml` (1 rank per run) for each seed through the driver's
sweep (resumable: DIR keeps the runs), with any `-p` overrides on top.  Prints
per run: force evaluations, wall time, broken bonds, spans with a primary
(through) crack, the suction of the first through crack, the window of the
primary cracks (last minus first), the secondary cracks seen before the first
and before the last primary crack, the primary cracks that started in the
bottom half, the final through and partial cracks and fragments; then the mean
and spread (max - min); the openings of the final through cracks; the
largest displacement of a point that keeps a bond and the points whose bonds
all broke, with their largest displacement.  The crack history of each run (doc/postprocessing.md)
is drawn as x along the bar against the suction at which each crack first
showed and at which it went through, notches shaded, to
doc/figures/bar_history.png.
"""

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from pydriver import post, sweep  # noqa: E402
from pydriver.geometry import bar_notch_centres  # noqa: E402
from pydriver.scene import load  # noqa: E402
from pydriver.units import KPA, MM  # noqa: E402

COLUMNS = ("fevals", "wall s", "broken", "spans", "first kPa", "window", "sec<1st", "sec<last",
           "base", "through", "partial", "fragments")
SMOKE = {"geometry.length": 0.06, "geometry.grid": [40, 7, 2], "container.notches": 2,
         "loading.steps": 40, "loading.suction_end": 120e3, "output.dump_every": 10,
         "output.map_steps": [40]}


def row_of(d):
    res = json.loads((d / "result.json").read_text())
    kpa = lambda v: np.nan if v is None else v * KPA          # noqa: E731
    h = res["crack_history"]
    return [res["force_evaluations"], res["wall_time_s"], res["bonds_broken"],
            res["through_spans"], kpa(res["first_through_Pa"]), kpa(res["primary_window_Pa"]),
            res["partial_first"], res["secondary_early"], res["primary_from_base"],
            sum(c["through_Pa"] is not None for c in h), sum(c["through_Pa"] is None for c in h),
            res["final_fragments"]]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--out", default=str(ROOT / "sweeps" / "bar_calibrated"))
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("-p", "--param", action="append", default=[], metavar="FIELD=V")
    ap.add_argument("--figure", default=str(ROOT / "doc" / "figures" / "bar_history.png"))
    ap.add_argument("--smoke", action="store_true",
                    help="a 60 mm bar of 560 points with two notches in 40 steps (the test "
                         "suite's smoke run)")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    over = {"solver.nprocs": 1, **(SMOKE if args.smoke else {}),
            **sweep.parse_overrides(args.param)}
    scene = load(ROOT / "inputs" / "bar.toml").with_params(over)
    runs = sweep.run_points(scene, [{"scene.seed": s} for s in seeds], args.out, jobs=args.jobs)
    table = [(seed, row_of(d)) for seed, (_sc, _res, d) in zip(seeds, runs)]
    w = 9
    print(f"{'seed':>5} " + " ".join(f"{h:>{w}}" for h in COLUMNS))
    for seed, v in table:
        print(f"{seed:>5} " + " ".join(f"{x:>{w}.4g}" for x in v))
    arr = np.array([v for _, v in table], float)
    warnings.simplefilter("ignore", RuntimeWarning)           # a column of nan stays nan
    print(f"{'mean':>5} " + " ".join(f"{x:>{w}.4g}" for x in np.nanmean(arr, 0)))
    print(f"{'sprd':>5} " + " ".join(f"{x:>{w}.4g}" for x in np.nanmax(arr, 0) - np.nanmin(arr, 0)))

    # openings of the final through cracks from the positions: the relative
    # displacement of the broken bonds whose midpoint lies within a horizon of
    # the crack (median and 90th percentile, um)
    delta = scene["material"]["horizon"]
    print("\nopenings of the through cracks at the last load step (um, median / p90):")
    for seed, (sc, _res, d) in zip(seeds, runs):
        files = post.dump_files(d, sc.name)
        ref, fin = post.frame(files[0]), post.frame(files[max(files)])
        X, Y = ref["x"] / 1e6, fin["x"] / 1e6
        bfiles, _ = post.bond_files(d, sc.name)
        brk = post.read_local(bfiles[max(bfiles)])[:, :2].astype(int)
        k = np.searchsorted(ref["id"], brk)
        mid = 0.5 * (X[k[:, 0], 0] + X[k[:, 1], 0])
        jump = np.linalg.norm((Y[k[:, 1]] - Y[k[:, 0]]) - (X[k[:, 1]] - X[k[:, 0]]), axis=1)
        hist = json.loads((d / "result.json").read_text())["crack_history"]
        parts = []
        for c in hist:
            if c["through_Pa"] is None:
                continue
            near = np.abs(mid - c["x_mm"] / MM) <= delta
            if near.any():
                parts.append(f"{c['x_mm']:.0f} mm: {np.median(jump[near]) * 1e6:.1f} / "
                             f"{np.percentile(jump[near], 90) * 1e6:.1f}")
        print(f"  seed {seed}: " + "; ".join(parts))

    # do the pieces stay on the base?  The largest displacement of a point
    # that keeps an intact bond, and the points whose bonds all broke
    # (damage 1) with their largest displacement, at the last load step
    print("\ndisplacements at the last load step (um): largest of a point with bonds; "
          "points without bonds / their largest")
    for seed, (sc, _res, d) in zip(seeds, runs):
        files = post.dump_files(d, sc.name)
        ref, fin = post.frame(files[0]), post.frame(files[max(files)])
        order = np.searchsorted(fin["id"], ref["id"])
        u = np.linalg.norm(fin["x"][order] - ref["x"], axis=1)
        loose = fin["damage"][order] >= 1.0 - 1e-9
        free = f"{u[loose].max():.0f}" if loose.any() else "0"
        print(f"  seed {seed}: {u[~loose].max():.0f}; {int(loose.sum())} / {free}")

    plt = post.pyplot()
    fig, axes = plt.subplots(len(seeds), 1, figsize=(12, 2.4 * len(seeds) + 0.6), dpi=100,
                             constrained_layout=True, squeeze=False, sharex=True,
                             sharey=True)
    L = scene["geometry"]["length"] * MM
    half = 0.5 * scene["container"]["notch_width"] * MM
    for ax, seed, (_sc, res, d) in zip(axes[:, 0], seeds, runs):
        for xc in bar_notch_centres(scene):
            ax.axvspan(xc * MM - half, xc * MM + half, color="0.85", lw=0)
        for c in json.loads((d / "result.json").read_text())["crack_history"]:
            x, s0 = c["x_mm"], c["first_Pa"] * KPA
            colour = "tab:red" if c["primary"] else ("tab:orange" if c["through_Pa"] else "0.4")
            if c["through_Pa"] is not None:
                ax.plot([x, x], [s0, c["through_Pa"] * KPA], color=colour, lw=2)
                ax.plot(x, c["through_Pa"] * KPA, "s", color=colour, ms=6)
            ax.plot(x, s0, "o", mfc="white", mec=colour, ms=6)
        ax.set_xlim(0, L)
        ax.set_ylim(0, scene["loading"]["suction_end"] * KPA)
        ax.set_ylabel("suction (kPa)")
        ax.set_title(f"seed {seed}: {res['through_spans']} of {len(bar_notch_centres(scene)) - 1}"
                     f" spans with a primary crack, first through at "
                     f"{(res['first_through_Pa'] or np.nan) * KPA:.0f} kPa", fontsize=10)
    axes[-1, 0].set_xlabel("x along the bar (mm); grey: notches; circle: first seen, square: "
                           "through (red: primary of its span, orange: another through crack, "
                           "grey: partial)")
    fig.savefig(args.figure)
    print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
