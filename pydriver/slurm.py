"""A sweep as a SLURM job array, for clusters without a Python scheduler.

`python -m pydriver sweep SCENE -p ... -o DIR --emit slurm` writes

- `DIR/points.json`: every point of the sweep, in order, with its run id
  (scene hash), parameters and complete resolved scene;
- `DIR/sweep.sbatch`: an array job, one array task per point, each running
  `python -m pydriver point DIR/points.json $SLURM_ARRAY_TASK_ID` into the same
  run directory a local sweep uses (`DIR/<run id>`); `-j J` caps the tasks
  running at once (`--array=0-N%J`);
- `DIR/slurm/`: where SLURM writes each task's output.

Submit with `sbatch DIR/sweep.sbatch` (sbatch options on its command line,
`--time`, `--partition`, `--account`, override the script's).  A task whose
point is finished returns at once, so resubmitting the array after a failure
redoes only what is missing.  When the array is done, the sweep command with
`--collect` instead of `--emit slurm` assembles `DIR/results.csv` (the same
table a local sweep writes).
"""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

from .inputs import comment
from .rundir import write_atomic

POINTS = "points.json"
SCRIPT = "sweep.sbatch"


def emit(scene, resolved, outdir: Path, point_id, jobs: int | None = None) -> tuple[Path, Path]:
    """Write points.json and sweep.sbatch for the resolved points; returns their paths."""
    outdir = Path(outdir).resolve()
    points = [{"index": i, "run": point_id(sc), "parameters": p, "source": sc.source,
               "scene": sc.data} for i, (p, sc) in enumerate(resolved)]
    pfile = outdir / POINTS
    write_atomic(pfile, json.dumps({"tool": "pydriver", "kind": "sweep-points",
                                    "sweep": str(outdir), "scene": scene.source,
                                    "points": points}, indent=1, default=float))
    (outdir / "slurm").mkdir(exist_ok=True)
    ranks = max(sc["solver"]["nprocs"] for _, sc in resolved)
    n = len(points)
    array = f"0-{n - 1}" + (f"%{jobs}" if jobs else "")
    q = shlex.quote
    text = f"""#!/bin/bash
# peri-unsat sweep of {comment(scene.source)}: {n} point(s), one array task each.
# Written by `python -m pydriver sweep ... --emit slurm`; submit with
#   sbatch {q(str(outdir / SCRIPT))}
# and, when the array is done, assemble results.csv with the same sweep command
# and --collect instead of --emit slurm.  A finished point returns at once.
#SBATCH --job-name=peri-unsat-{scene.name}
#SBATCH --array={array}
#SBATCH --nodes=1
#SBATCH --ntasks={ranks}
#SBATCH --output={outdir}/slurm/%A_%a.out
# The Python with pydriver installed: the one that wrote this script, unless
# PERI_UNSAT_PYTHON names another (a cluster's own environment).
set -euo pipefail
cd "${{SLURM_SUBMIT_DIR:-$PWD}}"
PYTHON="${{PERI_UNSAT_PYTHON:-}}"
[ -n "$PYTHON" ] || PYTHON={q(sys.executable)}
exec "$PYTHON" -m pydriver point {q(str(pfile))} "${{SLURM_ARRAY_TASK_ID:?run under sbatch --array, or set it}}"
"""
    sfile = outdir / SCRIPT
    write_atomic(sfile, text)
    sfile.chmod(0o755)
    return pfile, sfile


def load_point(points_file, index) -> dict:
    """Entry `index` of a points file, with clear errors."""
    from .scene import SceneError

    try:
        rec = json.loads(Path(points_file).read_text())
    except (OSError, ValueError) as exc:
        raise SceneError(f"{points_file}: not a readable points file of `sweep --emit` ({exc})")
    if not isinstance(rec, dict) or rec.get("kind") != "sweep-points":
        raise SceneError(f"{points_file}: not a points file of `sweep --emit`")
    pts = rec["points"]
    try:
        i = int(index)
    except ValueError:
        raise SceneError(f"point index: must be an integer in [0, {len(pts) - 1}], got "
                         f"{index!r}") from None
    if not 0 <= i < len(pts):
        raise SceneError(f"point index: must be in [0, {len(pts) - 1}] ({points_file} has "
                         f"{len(pts)} points), got {i}")
    p = dict(pts[i])
    p["rundir"] = str(Path(rec["sweep"]) / p["run"])
    return p
