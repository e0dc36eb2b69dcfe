"""How a run's piece count depends on the post-processing threshold
output.open_strain, against the count from intact bonds alone.

    .venv/bin/python benchmarks/open_strain_table.py RUNDIR [RUNDIR ...] [--values 2.5e-3,5e-3,1e-2,2e-2]

For the last dump of each finished run: the pieces (components of at least 20
points) of the graph of the intact soil-soil bonds, and of the graph of the
"holding" bonds (intact, ends not parted by more than open_strain times the
length once the free shrinkage is removed) for each value.  A count that
moves with the threshold was decided by the post-processing, not the model.
"""

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from pydriver import post  # noqa: E402
from pydriver.scene import Scene  # noqa: E402
from pydriver.units import LENGTH, PRESSURE  # noqa: E402


def pieces(rundir, values):
    rundir = Path(rundir)
    rec = next(json.loads(f.read_text()) for f in rundir.glob("*.json")
               if f.name != "result.json")
    scene = Scene(rec["scene"], rec["source"])
    files = post.dump_files(rundir, scene.name)
    bfiles, bref = post.bond_files(rundir, scene.name)
    last = max(bfiles)
    ref, fin = post.frame(files[0]), post.frame(files[last])
    X, Y = ref["x"] / LENGTH, fin["x"] / LENGTH
    bonds = post.read_local(bref)[:, :2]
    brk = post.read_local(bfiles[last])[:, :2]
    P = scene.suction_stress(fin["suction"] / PRESSURE) / (3.0 * scene.bulk_shear()[0])
    intact = post.bond_metrics(fin["id"], bonds, brk)["fragments"]
    held = [post.bond_metrics(fin["id"], bonds, brk, opening=(X, Y, P, v))["fragments"]
            for v in values]
    return scene, last, len(brk), intact, held


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("rundirs", nargs="+")
    ap.add_argument("--values", default="2.5e-3,5e-3,1e-2,2e-2")
    a = ap.parse_args(argv)
    values = [float(v) for v in a.values.split(",")]
    print("| run | load step | broken bonds | pieces, intact bonds | "
          + " | ".join(f"open_strain {v:g}" for v in values) + " |")
    print("|---" * (4 + len(values)) + "|")
    for d in a.rundirs:
        scene, last, nb, intact, held = pieces(d, values)
        print(f"| {Path(d).name} ({scene.name}) | {last} | {nb} | {intact} | "
              + " | ".join(str(h) for h in held) + " |", flush=True)


if __name__ == "__main__":
    main()
