"""Parameter sweeps over any scene field, run in parallel on the local cores.

Each run's parameter point is its identity: it names the run directory
(`section.field=value,...`) and is stored with its results.  Finished runs
have `result.json` (written last, atomically); a killed sweep resumes by
skipping them and redoing any run without it.  All results land in one CSV
table, rewritten atomically after every finished run.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import os
import re
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

from . import runner
from .scene import Scene, SceneError, load


def grid(params: dict[str, list]) -> list[dict]:
    """All combinations of the listed values, in a stable order."""
    keys = list(params)
    for k, v in params.items():
        if not isinstance(v, (list, tuple)) or not v:
            raise SceneError(f"sweep parameter {k}: needs a non-empty list of values")
    return [dict(zip(keys, combo)) for combo in itertools.product(*(params[k] for k in keys))]


def point_id(point: dict) -> str:
    """Directory name of a parameter point, e.g. `material.horizon=0.0022,fracture.energy=1`."""
    parts = []
    for k in sorted(point):
        v = point[k]
        sv = f"{v:.6g}" if isinstance(v, float) else str(v)
        parts.append(f"{k}={sv}")
    name = ",".join(parts) or "base"
    return re.sub(r"[^A-Za-z0-9_.,=+-]", "_", name)


def _one(scene_data, source, point, rundir, nprocs):
    scene = Scene(scene_data, source).with_params(point)
    res = runner.run(scene, rundir, nprocs=nprocs, progress=False)
    return point, res


def parse_values(text: str):
    """'0.002,0.003' -> [0.002, 0.003] (numbers where possible)."""
    out = []
    for w in text.split(","):
        w = w.strip()
        try:
            out.append(int(w))
        except ValueError:
            try:
                out.append(float(w))
            except ValueError:
                out.append({"true": True, "false": False}.get(w.lower(), w))
    return out


def run_sweep(scene: Scene | str, params: dict[str, list] | list[dict], outdir,
              jobs: int | None = None, nprocs: int = 1, progress: bool = True):
    """Run every parameter point not yet finished; return the rows of the table."""
    if not isinstance(scene, Scene):
        scene = load(scene)
    points = grid(params) if isinstance(params, dict) else list(params)
    for p in points:
        scene.with_params(p)                 # validate every point before running any
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    (outdir / "sweep.json").write_text(json.dumps(
        {"scene": scene.source, "points": points}, indent=1, default=float))
    jobs = jobs or max(1, (os.cpu_count() or 1) // nprocs)
    todo = [p for p in points if not runner.is_done(outdir / point_id(p))]
    done = len(points) - len(todo)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(points), initial=done, desc=f"sweep {scene.name}", unit="run")
    failures = []
    if todo:
        steps_of = {point_id(p): scene.with_params(p)["loading"]["steps"] for p in todo}
        watch = _StepBars(outdir, steps_of) if progress else None
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futs = {pool.submit(_one, scene.data, scene.source, p, outdir / point_id(p), nprocs): p
                    for p in todo}
            pending = set(futs)
            while pending:
                finished, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                if watch is not None:
                    watch.update()
                for fut in finished:
                    p = futs[fut]
                    try:
                        fut.result()
                    except Exception as exc:       # the others go on; reported at the end
                        failures.append((p, str(exc)[-2000:]))
                    write_table(outdir, points)
                    if watch is not None:
                        watch.finish(point_id(p))
                    if bar is not None:
                        bar.update(1)
        if watch is not None:
            watch.close()
    if bar is not None:
        bar.close()
    rows = write_table(outdir, points)
    if failures:
        msg = "\n".join(f"{point_id(p)}: {e}" for p, e in failures)
        raise RuntimeError(f"{len(failures)} sweep run(s) failed:\n{msg}")
    return rows


class _StepBars:
    """One progress bar over load steps per running run, fed by the per-step
    lines its LAMMPS writes to log.lammps (flushed after every load step)."""

    def __init__(self, outdir, steps_of):
        from tqdm import tqdm
        self.tqdm, self.outdir, self.steps_of, self.bars = tqdm, Path(outdir), steps_of, {}

    def update(self):
        for rid, total in self.steps_of.items():
            log = self.outdir / rid / "log.lammps"
            if not log.exists():
                continue
            n = _count_steps(log)
            if rid not in self.bars:
                self.bars[rid] = self.tqdm(total=total, desc=rid[:40], unit="step",
                                           position=len(self.bars) + 1, leave=False)
            b = self.bars[rid]
            b.update(n - b.n)

    def finish(self, rid):
        self.steps_of.pop(rid, None)
        b = self.bars.pop(rid, None)
        if b is not None:
            b.close()

    def close(self):
        for b in self.bars.values():
            b.close()


def _count_steps(log: Path) -> int:
    n, inside = 0, False
    for line in log.read_text(errors="replace").splitlines():
        if line.split()[:3] == ["step", "suction", "Sr*s"]:
            inside = True
        elif inside:
            if runner.parse_step_line(line) is None:
                inside = False
            else:
                n += 1
    return n


def write_table(outdir: Path, points: list[dict]) -> list[dict]:
    """results.csv: one row per finished run, parameters first."""
    rows = []
    for p in points:
        f = outdir / point_id(p) / "result.json"
        if f.exists():
            res = json.loads(f.read_text())
            rows.append({"run": point_id(p), **p, **res})
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    w.writerows(rows)
    runner.write_atomic(outdir / "results.csv", buf.getvalue())
    return rows
