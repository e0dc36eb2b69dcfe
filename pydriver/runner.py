"""Run one scene: write its inputs, run `lmp` (MPI ranks as asked), follow the
per-load-step lines with a progress bar, record the results.

A run directory holds `<name>.data/.in/.json`, `log.lammps`, `steps.csv`,
`dumps/` and, written last and atomically, `result.json`: a directory without
`result.json` is not a finished run (a sweep redoes it).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import time
from pathlib import Path

from . import inputs
from .plugin import lammps_env, lmp_command

STEP_COLUMNS = ("step", "suction", "sigma", "passes", "broken", "total", "fnorm", "iters",
                "fevals")


def parse_step_line(line: str):
    """A per-load-step line of peri/unsat/relax as a dict, or None."""
    words = line.split()
    if len(words) < 9:
        return None
    try:
        vals = [float(w) for w in words[:9]]
    except ValueError:
        return None
    row = dict(zip(STEP_COLUMNS, vals))
    for k in ("step", "passes", "broken", "total", "iters", "fevals"):
        row[k] = int(row[k])
    row["converged"] = "not converged" not in line
    return row


def write_atomic(path: Path, text: str):
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def is_done(rundir: Path) -> bool:
    return (Path(rundir) / "result.json").exists()


def run(scene, rundir, nprocs: int | None = None, progress: bool = True, postprocess=True,
        position: int = 0):
    """Run a scene in rundir; returns the result dict (also in result.json)."""
    rundir = Path(rundir)
    if rundir.exists() and not is_done(rundir):
        shutil.rmtree(rundir)                     # a half-finished run starts again
    rundir.mkdir(parents=True, exist_ok=True)
    nprocs = nprocs or scene["solver"]["nprocs"]
    name = scene.name
    t0 = time.time()
    geom = inputs.write(scene, rundir)
    cmd = lmp_command(nprocs) + ["-in", f"{name}.in", "-log", "log.lammps", "-nocite"]
    steps = []
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=scene["loading"]["steps"], desc=name, unit="step", position=position,
                   leave=position == 0)
    inside = False
    with subprocess.Popen(cmd, cwd=rundir, env=lammps_env(), stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True) as proc:
        tail = []
        for line in proc.stdout:
            tail = (tail + [line])[-40:]
            if line.split()[:3] == ["step", "suction", "Sr*s"]:
                inside = True
                continue
            if inside:
                row = parse_step_line(line)
                if row is None:
                    inside = False
                    continue
                steps.append(row)
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(broken=row["total"])
        rc = proc.wait()
    if bar is not None:
        bar.close()
    if rc != 0:
        raise RuntimeError(f"lmp failed in {rundir} (exit {rc}):\n" + "".join(tail))
    with open(rundir / "steps.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(STEP_COLUMNS) + ["converged"])
        w.writeheader()
        w.writerows(steps)
    result = {
        "scene": name, "kind": scene.kind, "seed": scene["scene"]["seed"], "nprocs": nprocs,
        "points": int(geom.soil.sum()), "container_points": int((~geom.soil).sum()),
        "load_steps": len(steps), "force_evaluations": sum(r["fevals"] for r in steps),
        "minimizer_iterations": sum(r["iters"] for r in steps),
        "passes": sum(r["passes"] for r in steps),
        "bonds_broken": steps[-1]["total"] if steps else 0,
        "unconverged_steps": sum(not r["converged"] for r in steps),
        "wall_time_s": None,
    }
    if postprocess:
        from . import post
        result.update(post.summarise(scene, rundir, steps))
    result["wall_time_s"] = round(time.time() - t0, 3)
    write_atomic(rundir / "result.json", json.dumps(result, indent=1, default=float))
    return result


def read_steps(rundir: Path) -> list[dict]:
    """The per-load-step table of a finished run (steps.csv)."""
    rows = []
    with open(Path(rundir) / "steps.csv") as fh:
        for r in csv.DictReader(fh):
            row = {k: float(r[k]) for k in STEP_COLUMNS}
            for k in ("step", "passes", "broken", "total", "iters", "fevals"):
                row[k] = int(row[k])
            row["converged"] = r["converged"] == "True"
            rows.append(row)
    return rows
