"""Parameter sweeps over any scene field, run in parallel on the local cores,
on a Dask cluster or as a SLURM job array (executors.py, slurm.py).

A sweep point is its complete resolved scene: its run directory is named by
the scene's hash (`rundir.scene_hash`, as signac names jobs), so equal points
are run once and a changed base scene never meets old results.  Finished runs
(complete, same hash) are skipped; a killed sweep resumes with the same
command.  Workers die with the sweep (and LAMMPS with its worker); a worker
lost mid-run has its point run again.  `results.csv` has one row per point,
rewritten atomically after every finished run, each row read from a run of
exactly that point.  A directory may take several sweeps of one base scene
(more values, other fields): sweep.json and results.csv keep the points of
the earlier ones; a sweep of another base scene lists only its own points.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import os
import sys
from pathlib import Path

from . import relax_table, schema
from .executors import DaskCluster, LocalPool
from .rundir import Lock, RunDirError, is_complete, scene_hash, staging_dirs, write_atomic
from .scene import Scene, SceneError, load

SWEEP_MARKER = ".peri-unsat-sweep"
MAX_POINTS = 10_000     # validating a point takes about 10 ms; a run takes minutes


def grid(params: dict[str, list]) -> list[dict]:
    """All combinations of the listed values, in a stable order."""
    keys = list(params)
    for k, v in params.items():
        if not isinstance(v, (list, tuple)) or not v:
            raise SceneError(f"sweep parameter {k}: needs a non-empty list of values")
    n = math.prod(len(v) for v in params.values())
    if n > MAX_POINTS:
        raise SceneError(f"sweep: {n} points ({' x '.join(str(len(v)) for v in params.values())}"
                         f" values) exceed the {MAX_POINTS} a sweep takes (each is a run, "
                         "validated before any runs); split it into several sweeps into the "
                         "same directory")
    return [dict(zip(keys, combo)) for combo in itertools.product(*(params[k] for k in keys))]


def point_id(scene: Scene) -> str:
    """Run directory name of a resolved sweep point: its scene hash."""
    return scene_hash(scene)


def parse_values(text: str, field: str):
    """The values of `-p field=V1,V2,...`, each typed by the field's declaration
    (schema.parse): '0.002,3 mm' for a length, '3,4' for an integer, 'true',
    a word for a choice or a string ('007' stays a string), and lists in
    brackets with ';' between items: '[10;20],[30]'."""
    return [schema.parse(field, w) for w in text.split(",")]


def parse_params(items) -> dict:
    """{field: [values]} of the `-p FIELD=V1,V2,...` items of a command line
    (the driver's sweep, the benchmarks' overrides); a SceneError names an
    item without a field or a value, and a field given twice."""
    params = {}
    for item in items:
        key, sep, vals = item.partition("=")
        key = key.strip()
        if not sep or not key or not vals.strip():
            raise schema.SceneError(f"--param {item!r}: expected FIELD=V1,V2,...")
        if key in params:
            raise schema.SceneError(f"--param {key}: given twice; list all its values in one "
                                    f"-p {key}=V1,V2,...")
        params[key] = parse_values(vals, key)
    return params


def parse_overrides(items) -> dict:
    """{field: value} of `-p FIELD=V` items that set one value each (a
    benchmark's changes to its scene); more than one value is a SceneError."""
    out = {}
    for key, vals in parse_params(items).items():
        if len(vals) != 1:
            raise schema.SceneError(f"--param {key}: one value here, not {len(vals)}")
        out[key] = vals[0]
    return out


def resolve(scene: Scene, points: list[dict], nprocs: int | None = None):
    """[(parameters, resolved scene)] with equal state points merged (first kept);
    every point is validated before anything runs."""
    out, seen, dup = [], {}, []
    for p in points:
        q = dict(p)
        if nprocs is not None:
            q.setdefault("solver.nprocs", nprocs)
        sc = scene.with_params(q)
        h = scene_hash(sc)
        if h in seen:
            dup.append((p, seen[h]))
            continue
        seen[h] = p
        out.append((p, sc))
    return out, dup


def run_points(scene: Scene, points: list[dict], outdir, jobs: int | None = None,
               nprocs: int | None = None, progress: bool = True, scheduler=None):
    """Run the points (resumable, as run_sweep) and return, in the order of the
    points, (resolved scene, results row, run directory) for each (a point equal
    to an earlier one shares its run)."""
    rows = run_sweep(scene, points, outdir, jobs=jobs, nprocs=nprocs, progress=progress,
                     scheduler=scheduler)
    by_run = {r["run"]: r for r in rows}
    out = []
    for p in points:
        q = dict(p)
        if nprocs is not None:
            q.setdefault("solver.nprocs", nprocs)
        sc = scene.with_params(q)
        out.append((sc, by_run[point_id(sc)], Path(outdir) / point_id(sc)))
    return out


def _claim_outdir(outdir: Path):
    if outdir.exists():
        if not outdir.is_dir():
            raise RunDirError(f"{outdir}: exists and is not a directory")
        if not (outdir / SWEEP_MARKER).exists() and any(outdir.iterdir()):
            raise RunDirError(f"{outdir}: exists and holds files the driver did not write (no "
                              f"{SWEEP_MARKER} marker); it is left untouched. Choose another "
                              "sweep directory")
    outdir.mkdir(parents=True, exist_ok=True)
    (outdir / SWEEP_MARKER).write_text(json.dumps({"tool": "pydriver", "kind": "sweep"}))


def run_sweep(scene: Scene | str, params: dict[str, list] | list[dict], outdir,
              jobs: int | None = None, nprocs: int | None = None, progress: bool = True,
              scheduler=None, collect: bool = False, emit: str | None = None):
    """Run every parameter point not yet finished; return the rows of the table.

    scheduler: None runs the points in a local process pool of `jobs` workers;
    a Dask scheduler address (or scheduler file, or `distributed.Client`) sends
    them to that cluster (see executors.py).  collect: run nothing, only
    assemble results.csv from the points' finished runs (after a job array).
    emit="slurm": run nothing, write a job array for the points (slurm.py)."""
    if not isinstance(scene, Scene):
        scene = load(scene)
    points = grid(params) if isinstance(params, dict) else list(params)
    resolved, dup = resolve(scene, points, nprocs)
    outdir = Path(outdir)
    if jobs is not None and jobs < 1:
        raise SceneError(f"jobs: must be >= 1, got {jobs}")
    executor = None
    if scheduler is not None:
        if jobs is not None:
            raise SceneError("jobs (-j): applies to the local executor; a Dask cluster runs as "
                             "many points at once as its workers have threads")
        executor = DaskCluster(scheduler)
    if emit is not None and emit != "slurm":
        raise SceneError(f"emit: the only job-array format is 'slurm', got {emit!r}")
    if emit and (collect or scheduler is not None):
        raise SceneError("emit: writes a job array and runs nothing; it goes with neither "
                         "--collect nor --scheduler")
    if scheduler is None and not collect and not emit:
        ranks = max(sc["solver"]["nprocs"] for _, sc in resolved)
        if ranks > (os.cpu_count() or 1):
            raise SceneError(f"solver.nprocs (or -n) = {ranks} exceeds the {os.cpu_count()} "
                             "cores of this machine")
    with Lock(outdir, "sweep directory"):
        _claim_outdir(outdir)
        return _sweep(scene, resolved, dup, outdir, jobs, progress, executor, collect, emit)


def _earlier_points(outdir: Path, base: str, current: set) -> tuple[list[dict], int]:
    """Points of earlier sweeps of the same base scene into this directory
    (sweep.json) that this sweep does not have: their rows stay in
    results.csv.  Also the number of points of earlier sweeps of another base
    scene (their runs stay in their directories; their table is theirs)."""
    try:
        rec = json.loads((outdir / "sweep.json").read_text())
    except (OSError, ValueError):
        return [], 0
    same, other = [], 0
    for q in rec.get("points", []):
        if not isinstance(q, dict) or not q.get("run") or q["run"] in current:
            continue
        if q.get("base_scene_hash", rec.get("base_scene_hash")) == base:
            same.append(q)
        else:
            other += 1
    return same, other


def _sweep(scene, resolved, dup, outdir, jobs, progress, executor=None, collect=False,
           emit=None):
    base = scene_hash(scene)
    current = [{"run": point_id(sc), "parameters": p, "base_scene_hash": base}
               for p, sc in resolved]
    earlier, other = _earlier_points(outdir, base, {q["run"] for q in current})
    if earlier and progress:
        print(f"{outdir}: results.csv keeps the {len(earlier)} point(s) of earlier sweeps of "
              "the same base scene")
    if other:
        print(f"{outdir}: {other} point(s) of an earlier sweep of another base scene are not "
              "in this sweep's results.csv (their runs stay in their directories; rerun that "
              "sweep's command to list them again, nothing is redone)", file=sys.stderr)
    write_atomic(outdir / "sweep.json", json.dumps(
        {"scene": scene.source, "base_scene_hash": base,
         "points": current + earlier,
         "merged": [{"parameters": p, "same_as": q} for p, q in dup]}, indent=1, default=float))
    table = [(p, point_id(sc)) for p, sc in resolved] + \
        [(q.get("parameters", {}), q["run"]) for q in earlier]
    if dup and progress:
        print(f"{len(dup)} point(s) resolve to the same scene as another and are run once: "
              + "; ".join(f"{p} = {q}" for p, q in dup))
    todo = [(p, sc) for p, sc in resolved if not is_complete(outdir / point_id(sc), point_id(sc))]
    if emit:
        from . import slurm
        pfile, sfile = slurm.emit(scene, resolved, outdir, point_id, jobs)
        print(f"wrote {sfile} ({len(resolved)} array task(s), {len(todo)} not finished) and "
              f"{pfile}; submit with: sbatch {sfile}")
    if emit:                # nothing has run: no results.csv yet
        return []
    if collect:
        mine = {point_id(sc) for _, sc in resolved}
        rows = [r for r in write_table(outdir, table) if r["run"] in mine]
        if collect and todo:
            print(f"{outdir}: {len(todo)} of {len(resolved)} point(s) not finished yet: "
                  + ", ".join(point_id(sc) for _, sc in todo) + " (--collect runs nothing)",
                  file=sys.stderr)
        return rows
    if executor is None:
        ranks = max(sc["solver"]["nprocs"] for _, sc in resolved)
        executor = LocalPool(jobs or max(1, (os.cpu_count() or 1) // ranks))
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(resolved), initial=len(resolved) - len(todo),
                   desc=f"sweep {scene.name}", unit="run")
    failures = []
    params_of = {point_id(sc): p for p, sc in todo}
    watch = _StepBars(outdir, {point_id(sc): sc["loading"]["steps"] for _, sc in todo}) \
        if progress and todo else None

    def done(rid, res, err):
        if err is not None:
            failures.append((params_of[rid], rid, err))
        write_table(outdir, table)
        if watch is not None:
            watch.finish(rid, res["load_steps"] if res else None)
        if bar is not None:
            bar.update(1)

    tasks = [(point_id(sc), (sc.data, sc.source, str((outdir / point_id(sc)).resolve())))
             for _, sc in todo]
    try:
        if tasks:
            executor.run(tasks, done, watch.update if watch is not None else (lambda: None))
    finally:
        if watch is not None:
            watch.close()
        if bar is not None:
            bar.close()
    mine = {point_id(sc) for _, sc in resolved}
    rows = [r for r in write_table(outdir, table) if r["run"] in mine]
    if failures:
        msg = "\n".join(f"{rid} {p}: {e}" for p, rid, e in failures)
        raise RuntimeError(f"{len(failures)} sweep run(s) failed:\n{msg}")
    return rows


class _StepBars:
    """One progress bar over load steps per running run, fed by the per-step
    lines its LAMMPS writes to the log of its staging directory (flushed after
    every load step); a finished run's bar is set to its final count."""

    def __init__(self, outdir, steps_of):
        from tqdm import tqdm
        self.tqdm, self.outdir, self.steps_of, self.bars = tqdm, Path(outdir), dict(steps_of), {}

    def _bar(self, rid):
        if rid not in self.bars:
            self.bars[rid] = self.tqdm(total=self.steps_of[rid], desc=rid, unit="step",
                                       position=len(self.bars) + 1, leave=False)
        return self.bars[rid]

    def update(self):
        for rid in list(self.steps_of):
            logs = [d / "log.lammps" for d in staging_dirs(self.outdir / rid)
                    if (d / "log.lammps").exists()]
            if not logs:
                continue
            log = max(logs, key=lambda f: f.stat().st_mtime)
            b = self._bar(rid)
            n = len(relax_table.read(log.read_text(errors="replace")))
            b.update(n - b.n)

    def finish(self, rid, nsteps=None):
        if rid not in self.steps_of:
            return
        if nsteps is not None:
            b = self._bar(rid)
            b.update(nsteps - b.n)
        self.steps_of.pop(rid, None)
        b = self.bars.pop(rid, None)
        if b is not None:
            b.close()

    def close(self):
        for b in self.bars.values():
            b.close()


def write_table(outdir: Path, points) -> list[dict]:
    """results.csv: one row per finished point, its parameters first, then the
    scalar values of its result.json; a row is taken only from a run whose
    scene hash is the point's.  points: (parameters,
    resolved scene or run id) pairs."""
    rows = []
    for p, sc in points:
        rid = sc if isinstance(sc, str) else point_id(sc)
        d = outdir / rid
        if not is_complete(d, rid):
            continue
        res = json.loads((d / "result.json").read_text())
        if res.get("scene_hash") != rid:
            continue
        # one value per cell: lists (the bar's crack history) stay in result.json
        rows.append({"run": rid, **p, **{k: v for k, v in res.items()
                                         if not isinstance(v, (list, dict))}})
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    w.writerows(rows)
    write_atomic(outdir / "results.csv", buf.getvalue())
    return rows
