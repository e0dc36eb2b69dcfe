"""Command line: python -m pydriver {check,write,run,sweep,maps} ...

  check SCENE                      validate a scene file
  write SCENE [-o DIR]             write DIR/<name>.data, .in, .json (default: next to SCENE;
                                   the .in then also runs from DIR's parent)
  run SCENE [-o DIR] [-n RANKS]    write, run lmp, post-process (maps, metrics, VTK)
  sweep SCENE -p FIELD=V1,V2 ... [-o DIR] [-j JOBS] [-n RANKS]
                                   every combination, in parallel, resumable
        [--scheduler ADDRESS]      ... as tasks of a Dask scheduler instead of local workers
        [--emit slurm]             ... write a SLURM job array for the points, run nothing
        [--collect]                ... run nothing, assemble results.csv of the finished points
  point POINTS INDEX               run point INDEX of a points file of `sweep --emit`
  fields                           the table of every scene field (unit, default, rule)
  maps RUNDIR [SCENE]              redo the post-processing of a finished run (SCENE, if
                                   given, must be the scene the run was made from)

Exit status: 0 done; 1 LAMMPS or a sweep run failed (its ERROR line is shown);
2 bad input (the field and the rule are shown); 3 a run finished without
reaching equilibrium at every load step (result.json says `converged: false`;
--allow-unconverged makes this 0); 4 `sweep --collect` found points not yet
finished; 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .rundir import (Lock, RunDirError, is_complete, read_marker, scene_hash, writable_path,
                     write_atomic)
from .scene import Scene, SceneError, load

EXIT_FAILED, EXIT_INPUT, EXIT_UNCONVERGED, EXIT_INCOMPLETE = 1, 2, 3, 4


def _count(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {v}")
    return v


def _parser():
    ap = argparse.ArgumentParser(prog="python -m pydriver", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    scene_help = "scene file (TOML, SI units; `fields` lists every field)"
    ranks_help = "MPI ranks per run (default: the scene's solver.nprocs, 1 unless set)"
    unconv_help = "exit 0 even if some load step did not reach equilibrium (default: exit 3)"
    prog_help = "no progress bars (default: bars on a terminal, none when stderr is redirected)"

    def cmd(name, text):
        return sub.add_parser(name, help=text, description=text)

    p = cmd("check", "validate a scene file and print its size and hash; runs nothing")
    p.add_argument("scene", help=scene_help)
    p = cmd("write", "write the LAMMPS input, data file and scene record of a scene")
    p.add_argument("scene", help=scene_help)
    p.add_argument("-o", "--out", metavar="DIR",
                   help="where to write them (default: next to SCENE; the input then also "
                        "runs from the folder above)")
    p = cmd("run", "write, run LAMMPS and post-process one scene into a run directory")
    p.add_argument("scene", help=scene_help)
    p.add_argument("-o", "--out", metavar="DIR",
                   help="run directory (default: runs/<scene name>); must be absent, empty or "
                        "a run directory of the driver")
    p.add_argument("-n", "--nprocs", type=_count, help=ranks_help)
    p.add_argument("--no-progress", action="store_true", help=prog_help)
    p.add_argument("--allow-unconverged", action="store_true", help=unconv_help)
    p = cmd("sweep", "run every combination of parameter values (parallel, resumable)")
    p.add_argument("scene", help=scene_help)
    p.add_argument("-p", "--param", action="append", default=[], metavar="FIELD=V1,V2,...",
                   help="a field and its values (repeat for more fields; lists as [a;b])")
    p.add_argument("-o", "--out", metavar="DIR",
                   help="sweep directory (default: sweeps/<scene name>); one run directory per "
                        "point, named by its scene hash, and results.csv")
    p.add_argument("-j", "--jobs", type=_count,
                   help="points run at once (default: cores / ranks per run)")
    p.add_argument("-n", "--nprocs", type=_count, help=ranks_help)
    p.add_argument("--no-progress", action="store_true", help=prog_help)
    p.add_argument("--allow-unconverged", action="store_true", help=unconv_help)
    how = p.add_mutually_exclusive_group()
    how.add_argument("--scheduler", metavar="ADDRESS",
                     help="run the points on this Dask scheduler (tcp://host:port or a "
                          "scheduler file; default: local worker processes)")
    how.add_argument("--emit", choices=["slurm"],
                     help="write DIR/sweep.sbatch (a job array) and DIR/points.json; run nothing")
    how.add_argument("--collect", action="store_true",
                     help="run nothing; write results.csv from the finished points")
    cmd("fields", "print the table of every scene field (unit, default, rule, meaning)")
    p = cmd("point", "run one point of a `sweep --emit slurm` points file (a job-array task)")
    p.add_argument("points", help="the points.json that `sweep --emit slurm` wrote")
    p.add_argument("index", help="the point's index (SLURM_ARRAY_TASK_ID)")
    p.add_argument("--allow-unconverged", action="store_true", help=unconv_help)
    p = cmd("maps", "redo the post-processing (metrics, maps, VTK) of a finished run")
    p.add_argument("rundir", help="a complete run directory of the driver")
    p.add_argument("scene", nargs="?",
                   help="the scene it was run from (default: the record in the run directory)")
    return ap


def _run_scene(rundir: Path, scene_arg: str | None) -> Scene:
    """The scene a finished run was made from; SCENE, if given, must be it."""
    if not rundir.is_dir() or read_marker(rundir) is None:
        raise RunDirError(f"{rundir}: not a run directory of the driver (no marker)")
    if not is_complete(rundir):
        raise RunDirError(f"{rundir}: the run in it is not complete (no result.json)")
    marker = read_marker(rundir)
    records = [f for f in rundir.glob("*.json") if f.name != "result.json"]
    own = None
    for f in records:
        try:
            rec = json.loads(f.read_text())
        except ValueError:
            continue
        if isinstance(rec, dict) and "scene" in rec and scene_hash(rec["scene"]) == marker.get(
                "scene_hash"):
            own = Scene(rec["scene"], str(f))
    if scene_arg is None:
        if own is None:
            raise RunDirError(f"{rundir}: its scene record is missing; give the SCENE file")
        return own
    scene = load(scene_arg)
    if scene_hash(scene) != marker.get("scene_hash"):
        if own is not None and scene_hash(scene.with_params(
                {"solver.nprocs": own["solver"]["nprocs"]})) == marker.get("scene_hash"):
            return own
        raise SceneError(f"{scene_arg}: is not the scene {rundir} was run from (scene hash "
                         f"{scene_hash(scene)} vs {marker.get('scene_hash')}); give the run's "
                         "own scene or leave SCENE out")
    return scene


def _point(args):
    """One point of a `sweep --emit` points file (a job-array task)."""
    from . import executors, slurm

    p = slurm.load_point(args.points, args.index)
    scene = Scene(p["scene"], p["source"])
    if scene_hash(scene) != p["run"]:
        raise SceneError(f"{args.points}: point {args.index}'s scene does not hash to its run id "
                         f"{p['run']} (the file was edited); emit it again")
    res = executors.run_point(p["scene"], p["source"], p["rundir"])
    print(json.dumps({"run": p["run"], "parameters": p["parameters"], **res}, indent=1,
                     default=float))
    if not res.get("converged", True) and not args.allow_unconverged:
        print(f"{p['rundir']}: NOT CONVERGED (see its log.lammps)", file=sys.stderr)
        return EXIT_UNCONVERGED
    return 0


def main(argv=None):
    args = _parser().parse_args(argv)
    from . import inputs, post, runner, sweep

    # progress bars only on a terminal: frames would fill a redirected stderr
    progress = not getattr(args, "no_progress", True) and sys.stderr.isatty()

    try:
        if args.cmd == "maps":
            rundir = Path(args.rundir)
            if not rundir.is_dir():               # before the lock, which would make folders
                raise RunDirError(f"{rundir}: no such run directory")
            with Lock(rundir):                    # no run may replace it meanwhile
                scene = _run_scene(rundir, args.scene)
                steps = runner.read_steps(rundir)
                summary = post.summarise(scene, rundir, steps)
                # result.json holds the new post-processing (the run's own fields kept)
                res = json.loads((rundir / "result.json").read_text())
                res.update(summary)
                write_atomic(rundir / "result.json", json.dumps(res, indent=1, default=float))
                print(json.dumps(summary, indent=1, default=float))
            return 0
        if args.cmd == "point":
            return _point(args)
        if args.cmd == "fields":
            from . import schema
            print(schema.table(), end="")
            return 0
        scene = load(args.scene)
        if args.cmd == "check":
            strain, at = scene.max_shrinkage_strain()
            points = f"{scene.n_soil()} soil points"
            if scene.kind == "bar" and scene["container"]["notch_style"] == "ridge":
                from . import geometry
                n = int(geometry.build(scene).soil.sum())
                points = f"{scene.n_soil()} grid cells, {n} soil points beside the ridges"
            print(f"{args.scene}: ok ({scene.kind}, {points}, scene hash "
                  f"{scene_hash(scene)}, largest free-shrinkage strain {strain:.3g})")
        elif args.cmd == "write":
            out = writable_path(args.out if args.out is not None else Path(args.scene).parent)
            alt = None if args.out is not None else (Path(args.scene).resolve().parent.name
                                                     or None)
            geom = inputs.write(scene, out, alt_dir=alt)
            print(f"wrote {out / scene.name}.in/.data/.json: {geom.counts()}")
        elif args.cmd == "run":
            out = args.out if args.out is not None else Path("runs") / scene.name
            res = runner.run(scene, out, nprocs=args.nprocs, progress=progress,
                             analyse=post.summarise)
            print(json.dumps(res, indent=1, default=float))
            if not res["converged"]:
                print(f"{out}: NOT CONVERGED: {res['unconverged_steps']} load step(s) without "
                      f"equilibrium, {res['capped_steps']} capped, "
                      f"{res['load_steps']} of {res['load_steps_requested']} run"
                      + (f" (stopped at load step {res['stopped_at_step']})"
                         if res["stopped_at_step"] else "")
                      + "; see log.lammps", file=sys.stderr)
                if not args.allow_unconverged:
                    return EXIT_UNCONVERGED
        elif args.cmd == "sweep":
            params = sweep.parse_params(args.param)
            out = writable_path(args.out if args.out is not None else Path("sweeps") / scene.name,
                                "sweep directory")
            rows = sweep.run_sweep(scene, params, out, jobs=args.jobs, nprocs=args.nprocs,
                                   progress=progress, scheduler=args.scheduler,
                                   collect=args.collect, emit=args.emit)
            if args.emit:
                return 0
            bad = [r["run"] for r in rows if str(r.get("converged")) != "True"]
            print(f"{len(rows)} runs in {out / 'results.csv'}")
            if args.collect and len(rows) < len(sweep.resolve(scene, sweep.grid(params),
                                                              args.nprocs)[0]):
                return EXIT_INCOMPLETE
            if bad:
                print(f"NOT CONVERGED: {len(bad)} run(s): {', '.join(bad)}", file=sys.stderr)
                if not args.allow_unconverged:
                    return EXIT_UNCONVERGED
    except (SceneError, RunDirError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except runner.RunError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except ConnectionError as exc:        # no Dask scheduler at the address
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except RuntimeError as exc:           # sweep failures (each with its LAMMPS error)
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except OSError as exc:                # the file system refused (full, read-only, gone)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
