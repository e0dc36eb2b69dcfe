"""Suction through the thickness and where the cracks start, from a drying run.

Reads a finished run directory of a flow scene (e.g. `python -m pydriver run
inputs/bar_drying.toml -o runs/bar_drying`) and prints, for every dumped load
step, the mean suction of each point layer (reference height) and how the
soil-soil bonds broken so far lie: both ends in the top layer, in the bottom
layer, or elsewhere; draws the profiles (suction against height) into
FIGURE.

    .venv/bin/python benchmarks/drying_profiles.py RUNDIR [--figure FIG.png]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from pydriver import post  # noqa: E402
from pydriver.units import LENGTH, MM  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("rundir")
    ap.add_argument("--figure", default=None)
    ap.add_argument("--bins", type=int, default=8,
                    help="height bins for points not in layers (default 8)")
    args = ap.parse_args(argv)
    run = Path(args.rundir)
    rec = next(json.loads(f.read_text()) for f in run.glob("*.json")
               if f.name != "result.json" and "scene" in json.loads(f.read_text()))
    name = rec["scene"]["scene"]["name"]
    step_time = rec["scene"]["loading"]["duration"] / rec["scene"]["loading"]["steps"]
    files = post.dump_files(run, name)
    ref = post.frame(files[0])
    z0 = np.round(ref["x"][:, 2], 3)
    layers = np.unique(z0)
    if len(layers) > args.bins:             # irregular points (disc): equal height bins
        edges = np.linspace(z0.min(), z0.max() + 1e-9, args.bins + 1)
        k = np.clip(np.digitize(z0, edges) - 1, 0, args.bins - 1)
        layers = 0.5 * (edges[:-1] + edges[1:])
        z0 = layers[k]
    zmap = dict(zip(ref["id"], z0))
    print(f"{name}: {len(layers)} point layers (or height bins) at z = "
          + ", ".join(f"{z / LENGTH * MM:.3g}" for z in layers) + " mm")
    print(f"{'step':>5} {'time h':>7} " + " ".join(f"{'s(z%d) kPa' % k:>11}" for k in
                                                  range(len(layers)))
          + f" {'broken':>7} {'top':>5} {'bottom':>6} {'other':>6}")
    profiles = []
    for k, f in sorted(files.items()):
        if k == 0:
            continue
        fr = post.frame(f)
        s = fr["suction"]
        z = np.array([zmap[i] for i in fr["id"]])
        means = [float(s[z == lz].mean()) for lz in layers]
        profiles.append((k, means))
        b = run / "dumps" / f"{name}.broken.{k:04d}.dump"
        tt = bb = oth = 0
        if b.exists():
            bonds = post.read_local(b)
            if len(bonds):
                za = np.array([zmap.get(int(a), np.nan) for a in bonds[:, 0]])
                zb = np.array([zmap.get(int(c), np.nan) for c in bonds[:, 1]])
                tt = int(np.sum((za == layers[-1]) & (zb == layers[-1])))
                bb = int(np.sum((za == layers[0]) & (zb == layers[0])))
                oth = len(bonds) - tt - bb
        print(f"{k:5d} {k * step_time / 3600:7.2f} " + " ".join(f"{m:11.4g}" for m in means)
              + f" {tt + bb + oth:7d} {tt:5d} {bb:6d} {oth:6d}")
    if args.figure:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(6, 4), dpi=120, constrained_layout=True)
        pick = profiles[:: max(1, len(profiles) // 6)]
        for k, means in pick:
            ax.plot(means, layers / LENGTH * MM, "o-", label=f"step {k}, "
                    f"{k * step_time / 3600:.1f} h")
        ax.set_xscale("log")
        ax.set_xlabel("mean suction of the point layer (kPa)")
        ax.set_ylabel("height z (mm)")
        ax.set_title(f"{name}: suction through the thickness")
        ax.legend(fontsize=7)
        fig.savefig(args.figure)
        print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
