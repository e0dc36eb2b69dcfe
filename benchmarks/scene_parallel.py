"""A shipped input on one core, on two threads and on two MPI ranks: wall time and result.

    .venv/bin/python benchmarks/scene_parallel.py [--input inputs/bar.in] [--steps N]
                                                  [--mode MODE] [--ftol F]
                                                  [--masses adr,block]
                                                  [--ways serial,omp 2,2 ranks]
                                                  [--repeat 2] [--plugin-dirs A,B]

Runs `lmp -in INPUT` in a scratch copy of inputs/ in three ways, in turn
(so a drift of the machine hits all of them): one rank (`serial`), one rank
with the pair's bond loops on two threads (`-sf omp -pk omp 2`: `omp 2`), and
two MPI ranks (`2 ranks`); `--ways` picks some of them.  `--steps N` cuts
the relax command to its first N load steps, `--mode MODE` sets its mode
(the input's other relax keywords must suit that mode), `--ftol F` its force
tolerance; `--masses adr,block` runs every way with each `mass` of mode
dynamic (the relax command in mode dynamic; replacing the input's own) and
adds the ratio of each row's wall time to the first's.  `--plugin-dirs A,B`
runs every way with each plugin build (a directory holding
peri_unsatplugin.so, e.g. one built from an older commit) and adds the ratio
of each build's wall time to the first's.  Prints per way
and build: the median wall time of `--repeat` runs, the force evaluations,
the broken bonds (the same for every way: each way gives the serial result
to round-off) and the speed over the first row.
"""

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from pydriver import lammps_env, lmp_command  # noqa: E402

WAYS = {"serial": (1, []), "omp 2": (1, ["-sf", "omp", "-pk", "omp", "2"]), "2 ranks": (2, [])}
SUMMARY = re.compile(r"peri/unsat/relax: (\d+) load steps, .*?(\d+) force evaluations .*?"
                     r"(\d+) bonds broken")


def run_once(workdir, name, nprocs, extra, plugin_dir):
    env = lammps_env()
    if plugin_dir:    # that build alone on the plugin path
        env["PERI_UNSAT_PLUGIN_DIR"] = str(plugin_dir)
        env["LAMMPS_PLUGIN_PATH"] = str(plugin_dir)
    env.setdefault("OMP_NUM_THREADS", "1")
    t0 = time.perf_counter()
    p = subprocess.run(lmp_command(nprocs) + ["-in", name, "-nocite", "-log", "none"] + extra,
                       cwd=workdir, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"scene_parallel: {' '.join(extra) or nprocs} failed:\n"
                         + p.stdout[-2000:] + p.stderr[-1000:])
    m = SUMMARY.search(p.stdout)
    if not m:
        raise SystemExit("scene_parallel: no relax summary in the output")
    return wall, int(m.group(2)), int(m.group(3))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--input", default="inputs/bar.in")
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--mode", default=None, help="the relax command's mode (e.g. newton)")
    ap.add_argument("--ftol", type=float, default=None, help="the relax command's ftol")
    ap.add_argument("--ways", default=",".join(WAYS), help="comma-separated, of: " + ", ".join(WAYS))
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--plugin-dirs", default="", help="comma-separated plugin build directories")
    ap.add_argument("--masses", default="", help="comma-separated masses of mode dynamic")
    args = ap.parse_args(argv)
    src = (ROOT / args.input).resolve()
    builds = [Path(d).resolve() for d in args.plugin_dirs.split(",") if d] or [None]
    unknown = [w for w in args.ways.split(",") if w not in WAYS]
    if unknown:
        raise SystemExit(f"scene_parallel: --ways {','.join(unknown)}: each way must be one of "
                         + ", ".join(WAYS))
    ways = {w: WAYS[w] for w in args.ways.split(",")}

    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp) / "inputs"
        shutil.copytree(src.parent, work, ignore=shutil.ignore_patterns("dumps", "*.vtk"))
        text = src.read_text()
        if args.steps:
            text = re.sub(r"^(peri/unsat/relax\s+)\d+", rf"\g<1>{args.steps}", text, flags=re.M)
        if args.mode:
            text, n = re.subn(r"^(peri/unsat/relax\s+\d+\s+mode\s+)\S+", rf"\g<1>{args.mode}",
                              text, flags=re.M)
            if n != 1:
                raise SystemExit(f"scene_parallel: no 'peri/unsat/relax N mode ...' line in {src}")
        if args.ftol is not None:
            if not args.ftol > 0:
                raise SystemExit(f"scene_parallel: --ftol {args.ftol}: must be > 0")
            text, n = re.subn(r"^(peri/unsat/relax\s.*?\sftol\s+)\S+", rf"\g<1>{args.ftol:g}",
                              text, flags=re.M)
            if n != 1:
                raise SystemExit(f"scene_parallel: no 'peri/unsat/relax ... ftol F' line in {src}")
        names = {"": src.name}
        for mass in (m for m in args.masses.split(",") if m):
            if not re.search(r"^peri/unsat/relax\s+\d+\s+mode\s+dynamic\b", text, flags=re.M):
                raise SystemExit(f"scene_parallel: --masses needs 'peri/unsat/relax N mode dynamic' "
                                 f"in {src} (or --mode dynamic)")
            names[mass] = f"{src.stem}.{mass}{src.suffix}"
            given = r"^(peri/unsat/relax\s.*?\smass\s+)\S+"    # the input's own mass, replaced
            if re.search(given, text, flags=re.M):
                text_mass = re.sub(given, rf"\g<1>{mass}", text, count=1, flags=re.M)
            else:
                text_mass = re.sub(r"^(peri/unsat/relax\s+\d+\s+mode\s+dynamic)",
                                   rf"\g<1> mass {mass}", text, flags=re.M)
            (work / names[mass]).write_text(text_mass)
        if len(names) > 1:
            del names[""]
        else:
            (work / src.name).write_text(text)
        for rep in range(args.repeat):
            for b in builds:
                for mass, name in names.items():
                    for way, (nprocs, extra) in ways.items():
                        build = str(b) if b else "this build"
                        tag = (way, build + (f", mass {mass}" if mass else ""))
                        print(f"\rrun {rep + 1}/{args.repeat}: {way:<8} {tag[1][-40:]:<40}", end="",
                              file=sys.stderr, flush=True)
                        shutil.rmtree(work / "dumps", ignore_errors=True)
                        res.setdefault(tag, []).append(run_once(work, name, nprocs, extra, b))
        print(file=sys.stderr)

    first = next(iter(res))
    t_first = float(np.median([r[0] for r in res[first]]))
    steps = f", first {args.steps} load steps" if args.steps else ""
    steps += f", mode {args.mode}" if args.mode else ""
    steps += f", ftol {args.ftol:g}" if args.ftol is not None else ""
    print(f"{args.input}{steps}: median of {args.repeat} runs per row, rows in turn "
          f"(OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', '1')} outside the omp rows)")
    print(f"{'way':<8} {'build':<40} {'wall s':>8} {'fevals':>8} {'broken':>7} {'speed':>6}")
    for (way, build), rs in res.items():
        t = float(np.median([r[0] for r in rs]))
        print(f"{way:<8} {build[-40:]:<40} {t:8.1f} {rs[0][1]:8d} {rs[0][2]:7d} {t_first / t:6.2f}")
    for mass in names:    # each mass takes its own path; the ways of one must agree
        broken = {rs[0][2] for (way, build), rs in res.items()
                  if not mass or build.endswith(f", mass {mass}")}
        if len(broken) > 1:
            print(f"warning: the ways broke different numbers of bonds{f' (mass {mass})' if mass else ''}: "
                  f"{sorted(broken)} (round-off can decide a bond at its criterion; compare the "
                  "crack sets)")


if __name__ == "__main__":
    main()
