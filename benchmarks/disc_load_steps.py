"""Load-step size against localisation on a 50 mm bonded disc (3,675 points).

    .venv/bin/python benchmarks/disc_load_steps.py [-o DIR] [-j JOBS] [-p FIELD=V ...]

The shipped disc scene shrunk to 50 mm, dried to 200 kPa, in single mode
(quasi-static, one break pass per load step) and in mode dynamic: coarse steps
(10 x 20 kPa; the suction stress jumps 0 -> 14.1 kPa in step 1), the same
coarse steps with adaptive sub-steps (solver.adapt 0.2 and 0.05) or sub-steps
by suction stress (solver.dstress), and a fine ramp (200 x 1 kPa).  Prints force evaluations (machine-independent),
wall time, broken bonds and the disc metrics of doc/postprocessing.md, and
writes the final damage maps side by side to doc/figures/disc50_load_steps.png.
Runs through the driver's sweep (resumable: DIR keeps the runs).
"""

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from pydriver import post, sweep  # noqa: E402
from pydriver.scene import load  # noqa: E402

# measured with the paper's retention curve (the disc shipped before its
# calibration): n = 2, s_c = 2.4e-4
PAPER_DISC = {"material.vg_n": 2.0, "fracture.soil.critical_stretch": 2.4e-4}
BASE = {**PAPER_DISC, "scene.name": "disc50", "solver.mode": "single", "solver.adapt": 0.0, "solver.dstress": 0.0,
        "geometry.diameter": 0.05, "geometry.points": 3675,
        "loading.suction_end": 200e3, "loading.steps": 10, "solver.nprocs": 1,
        "output.dump_every": 1, "output.map_steps": [10]}
VARIANTS = [
    ("10 x 20 kPa", {}),
    ("adapt 0.2", {"solver.adapt": 0.2}),
    ("adapt 0.05", {"solver.adapt": 0.05}),
    ("dstress 2 kPa", {"solver.dstress": 2e3}),
    ("200 x 1 kPa", {"loading.steps": 200, "output.dump_every": 10,
                     "output.map_steps": [200]}),
    ("dynamic", {"solver.mode": "dynamic"}),
    ("dynamic, dstress 2 kPa", {"solver.mode": "dynamic", "solver.dstress": 2e3}),
    ("dynamic, dstress 0.5 kPa", {"solver.mode": "dynamic",
                                               "solver.dstress": 0.5e3}),
    ("dynamic, 200 x 1 kPa", {"solver.mode": "dynamic", "loading.steps": 200,
                              "output.dump_every": 10, "output.map_steps": [200]}),
]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--out", default=str(ROOT / "sweeps" / "disc50_load_steps"))
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--figure", default=str(ROOT / "doc" / "figures" / "disc50_load_steps.png"))
    ap.add_argument("-p", "--param", action="append", default=[], metavar="FIELD=V",
                    help="a scene field on top of the script's (e.g. solver.mass=adr)")
    args = ap.parse_args(argv)
    scene = load(ROOT / "inputs" / "disc.toml").with_params(
        {**BASE, **sweep.parse_overrides(args.param)})
    runs = sweep.run_points(scene, [p for _, p in VARIANTS], args.out, jobs=args.jobs)
    print(f"{'variant':>38} {'fevals':>8} {'wall s':>7} {'broken':>7} {'CIF':>6} {'cells':>5} "
          f"{'junctions':>9}")
    frames, titles, X = [], [], None
    for (label, _), (sc, r, d) in zip(VARIANTS, runs):
        print(f"{label:>38} {r['force_evaluations']:>8} {r['wall_time_s']:>7.0f} "
              f"{r['bonds_broken']:>7} {r['final_cif']:>6.3f} {r['final_cells']:>5} "
              f"{r['final_junctions']:>9}")
        files = post.dump_files(d, sc.name)
        ref, last = post.frame(files[0]), post.frame(files[max(files)])
        X = ref["x"] / 1e6
        frames.append((last["x"] / 1e6, last["damage"]))
        titles.append(f"{label}: {r['force_evaluations']} evaluations")
    post.strip(args.figure, frames, X, "disc", 5.0, titles)
    print(f"wrote {args.figure}")
    print(json.dumps({lab: r["run"] for (lab, _), (_, r, _) in zip(VARIANTS, runs)}))


if __name__ == "__main__":
    main()
