"""Cost and error of the solver presets (fast, balanced, accurate) on the bar and a 50 mm disc.

    .venv/bin/python benchmarks/presets.py [-o DIR] [-j JOBS] [--scenes disc50,bar]

Each scene is run with its solver section replaced by `preset = P` alone (so
the preset sets every solver field it names; 1 rank per run, JOBS runs at a
time, through the driver's sweep: resumable, DIR keeps the runs).  Scenes:
the shipped disc shrunk to 50 mm (3,675 points) dried to 200 kPa in 10 load
steps, and the shipped bar (2,744 points, 250 load steps).  Prints, per scene
and preset: force evaluations (machine-independent) and their ratio to
`accurate`, wall time, broken bonds, the crack metrics (disc: cells,
junctions; bar: through and partial cracks), the suction of the first break,
and the damage-field difference against `accurate` (mean |d - d_acc| over the
points, and the share of points whose damage differs by more than 0.1).
Writes the final damage maps of each scene's presets side by side to
doc/figures/presets_<scene>.png.
"""

import argparse
import copy
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from pydriver import post, sweep  # noqa: E402
from pydriver.scene import load, validate  # noqa: E402

# measured with the paper's retention curve (the disc shipped before its
# calibration): n = 2, s_c = 2.4e-4
PAPER_DISC = {"material.vg_n": 2.0, "fracture.soil.critical_stretch": 2.4e-4}
# and the bar as shipped before its calibration: n = 2, glue strips, no scatter
PAPER_BAR = {"material.vg_n": 2.0, "container.notch_style": "strip",
             "fracture.soil.critical_stretch": 0.9e-4, "fracture.soil.scatter": "none",
             "output.dump_every": 10}
PRESETS = ["accurate", "balanced", "fast"]
SCENES = {
    "disc50": ("disc.toml", {**PAPER_DISC, "scene.name": "disc50", "geometry.diameter": 0.05,
                             "geometry.points": 3675, "loading.suction_end": 200e3,
                             "loading.steps": 10, "output.dump_every": 10,
                             "output.map_steps": [10]}),
    "bar": ("bar.toml", PAPER_BAR),
}


def base_scene(toml, params):
    raw = copy.deepcopy(load(ROOT / "inputs" / toml).raw)
    raw["solver"] = {"nprocs": 1}
    return validate(raw, source=toml).with_params(params)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--out", default=str(ROOT / "sweeps" / "presets"))
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--scenes", default="disc50,bar")
    ap.add_argument("--figures", default=str(ROOT / "doc" / "figures"))
    args = ap.parse_args(argv)
    for name in args.scenes.split(","):
        toml, params = SCENES[name]
        scene = base_scene(toml, params)
        points = [{"solver.preset": p} for p in PRESETS]
        out = Path(args.out) / name
        res = {}
        for preset, (sc, r, d) in zip(PRESETS, sweep.run_points(scene, points, out,
                                                               jobs=args.jobs)):
            files = post.dump_files(d, sc.name)
            ref, last = post.frame(files[0]), post.frame(files[max(files)])
            res[preset] = (r, ref["x"] / 1e6, last["x"] / 1e6, last["damage"])
        acc = res["accurate"]
        print(f"\n{name}: {scene.n_soil()} soil points, {scene['loading']['steps']} load steps")
        crack_cols = ("cells", "junctions") if scene.kind == "disc" else ("through", "partial")
        print(f"{'preset':>9} {'fevals':>8} {'vs acc':>7} {'wall s':>7} {'broken':>7} "
              f"{crack_cols[0]:>7} {crack_cols[1]:>9} {'1st break kPa':>13} {'mean |dd|':>9} "
              f"{'|dd|>0.1':>8}")
        for preset in PRESETS:
            r, _, _, dmg = res[preset]
            dd = np.abs(dmg - acc[3])
            keys = ("final_cells", "final_junctions") if scene.kind == "disc" else \
                ("final_primary", "final_secondary")
            c1, c2 = (r.get(k, "-") for k in keys)
            if r.get("stopped_at_step"):
                c2 = f"{c2} (stopped at step {r['stopped_at_step']}: not converged)"
            first = r["suction_first_break_Pa"]
            print(f"{preset:>9} {r['force_evaluations']:>8} "
                  f"{r['force_evaluations'] / acc[0]['force_evaluations']:>7.3f} "
                  f"{r['wall_time_s']:>7.0f} {r['bonds_broken']:>7} {c1:>7} {c2:>9} "
                  f"{(first or float('nan')) / 1e3:>13.4g} {dd.mean():>9.4f} "
                  f"{np.mean(dd > 0.1):>8.3f}")
        fig = Path(args.figures) / f"presets_{name}.png"
        X = acc[1]
        post.strip(fig, [(res[p][2], res[p][3]) for p in PRESETS], X, scene.kind,
                   scene["output"]["amplification"],
                   [f"{p}: {res[p][0]['force_evaluations']} force evaluations" for p in PRESETS])
        print(f"wrote {fig}")


if __name__ == "__main__":
    main()
