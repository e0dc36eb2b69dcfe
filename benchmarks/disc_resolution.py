"""Resolution and horizon ratio against cost and crack pattern on a 50 mm disc.

    .venv/bin/python benchmarks/disc_resolution.py [-o DIR] [-j JOBS] [-p FIELD=V ...]

The shipped disc scene (mode dynamic, sub-steps of at most 2 kPa in S_r s)
shrunk to 50 mm and dried to 200 kPa in 10 load steps, at three resolutions
with the horizon scaled with the point spacing (N = 1,840, 3,675, 7,350
points; horizon 3 mm x (3,675 / N)^(1/3)), and at N = 3,675 with three
horizons (2.2, 3 and 4 mm).  Prints force evaluations, wall time, bonds per
point, broken bonds, cells, fragments and the localisation share of
doc/postprocessing.md, and the first-break suction; the finest run is the
reference for the resolution rows (the point sets differ, so the comparison
is by metrics, not point by point).  Writes the final damage maps to
doc/figures/disc50_resolution.png.  Runs through the driver's sweep
(resumable: DIR keeps the runs).
"""

import argparse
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
BASE = {**PAPER_DISC, "scene.name": "disc50", "geometry.diameter": 0.05, "geometry.radius_min": 0.25e-3,
        "loading.suction_end": 200e3, "loading.steps": 10, "solver.nprocs": 1,
        "output.dump_every": 10, "output.map_steps": [10]}


def horizon(n):
    return round(3e-3 * (3675 / n) ** (1 / 3), 5)


VARIANTS = [(f"N {n}, horizon {horizon(n) * 1e3:.2f} mm",
             {"geometry.points": n, "material.horizon": horizon(n)}) for n in (1840, 3675, 7350)]
VARIANTS += [(f"N 3675, horizon {h * 1e3:g} mm", {"geometry.points": 3675, "material.horizon": h})
             for h in (2.2e-3, 4e-3)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--out", default=str(ROOT / "sweeps" / "disc50_resolution"))
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--figure", default=str(ROOT / "doc" / "figures" / "disc50_resolution.png"))
    ap.add_argument("-p", "--param", action="append", default=[], metavar="FIELD=V",
                    help="a scene field on top of the script's (e.g. solver.mass=adr)")
    args = ap.parse_args(argv)
    scene = load(ROOT / "inputs" / "disc.toml").with_params(
        {**BASE, **sweep.parse_overrides(args.param)})
    runs = sweep.run_points(scene, [p for _, p in VARIANTS], args.out, jobs=args.jobs)
    print(f"{'variant':>26} {'points':>6} {'fevals':>7} {'wall s':>6} {'bonds/pt':>8} "
          f"{'broken':>7} {'cells':>5} {'fragments':>9} {'share90':>7} {'1st break kPa':>13}")
    frames, titles = [], []
    for (label, _), (sc, r, d) in zip(VARIANTS, runs):
        files = post.dump_files(d, sc.name)
        ref, last = post.frame(files[0]), post.frame(files[max(files)])
        bonds, _ = post.read_local(post.bond_files(d, sc.name)[1]).shape
        n = len(ref["id"])
        print(f"{label:>26} {n:>6} {r['force_evaluations']:>7} {r['wall_time_s']:>6.0f} "
              f"{2 * bonds / n:>8.1f} {r['bonds_broken']:>7} {r['final_cells']:>5} "
              f"{r['final_fragments']:>9} {r['final_broken_share90']:>7.3f} "
              f"{r['suction_first_break_Pa'] / 1e3:>13.4g}")
        frames.append((ref["x"] / 1e6, last["x"] / 1e6, last["damage"]))
        titles.append(f"{label}: {r['force_evaluations']} evaluations")
    # each run has its own points: draw each panel from its own reference
    plt = post.pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(12.6, 8), dpi=100, constrained_layout=True)
    for ax, (X, Y, dmg), t in zip(axes.ravel(), frames, titles):
        P = post.deformed(X, Y, 5.0) * 1e3
        order = np.argsort(P[:, 2])      # top layer drawn last, as in the driver's maps
        sc = ax.scatter(P[order, 0], P[order, 1], c=dmg[order], s=post.disc_marker_size(ax, P),
                        cmap="turbo", vmin=0, vmax=1, linewidths=0)
        ax.set_aspect("equal")
        ax.set_title(t, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    for ax in axes.ravel()[len(frames):]:
        ax.axis("off")
    fig.colorbar(sc, ax=axes, label="damage", shrink=0.6)
    fig.savefig(args.figure)
    print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
