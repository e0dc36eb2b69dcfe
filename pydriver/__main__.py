"""Command line: python -m pydriver {check,write,run,sweep,maps} ...

  check SCENE                      validate a scene file
  write SCENE [-o DIR]             write DIR/<name>.data, .in, .json (default: next to SCENE;
                                   the .in then also runs from DIR's parent)
  run SCENE [-o DIR] [-n RANKS]    write, run lmp, post-process (maps, metrics, VTK)
  sweep SCENE -p FIELD=V1,V2 ... [-o DIR] [-j JOBS] [-n RANKS]
                                   every combination, in parallel, resumable
  maps RUNDIR SCENE                redo the post-processing of a finished run
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import inputs, post, runner, sweep
from .scene import SceneError, load


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m pydriver", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("check")
    p.add_argument("scene")
    p = sub.add_parser("write")
    p.add_argument("scene")
    p.add_argument("-o", "--out")
    p = sub.add_parser("run")
    p.add_argument("scene")
    p.add_argument("-o", "--out")
    p.add_argument("-n", "--nprocs", type=int)
    p.add_argument("--no-progress", action="store_true")
    p = sub.add_parser("sweep")
    p.add_argument("scene")
    p.add_argument("-p", "--param", action="append", default=[], metavar="FIELD=V1,V2,...")
    p.add_argument("-o", "--out")
    p.add_argument("-j", "--jobs", type=int)
    p.add_argument("-n", "--nprocs", type=int, default=1)
    p = sub.add_parser("maps")
    p.add_argument("rundir")
    p.add_argument("scene")
    args = ap.parse_args(argv)

    try:
        scene = load(args.scene)
        if args.cmd == "check":
            print(f"{args.scene}: ok ({scene.kind}, {scene.n_soil()} soil points)")
        elif args.cmd == "write":
            out = Path(args.out) if args.out else Path(args.scene).parent
            alt = None if args.out else (Path(args.scene).resolve().parent.name or None)
            geom = inputs.write(scene, out, alt_dir=alt)
            print(f"wrote {out / scene.name}.in/.data/.json: {geom.counts()}")
        elif args.cmd == "run":
            out = Path(args.out) if args.out else Path("runs") / scene.name
            res = runner.run(scene, out, nprocs=args.nprocs, progress=not args.no_progress)
            print(json.dumps(res, indent=1, default=float))
        elif args.cmd == "sweep":
            params = {}
            for item in args.param:
                key, sep, vals = item.partition("=")
                if not sep:
                    raise SceneError(f"--param {item}: expected FIELD=V1,V2,...")
                params[key] = sweep.parse_values(vals)
            out = Path(args.out) if args.out else Path("sweeps") / scene.name
            rows = sweep.run_sweep(scene, params, out, jobs=args.jobs, nprocs=args.nprocs)
            print(f"{len(rows)} runs in {out / 'results.csv'}")
        elif args.cmd == "maps":
            steps = runner.read_steps(Path(args.rundir))
            print(json.dumps(post.summarise(scene, args.rundir, steps), indent=1, default=float))
    except SceneError as exc:
        print(f"scene error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
