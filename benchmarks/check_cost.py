"""What the bond checks of mode dynamic cost: a few load steps of a shipped input, from a restart.

    .venv/bin/python benchmarks/check_cost.py [--input inputs/disc.in] [--start 40] [--steps 3]
                                              [--checks 10,5,3] [--screens no,yes]
                                              [--damps 1] [--nprocs 2] [--repeat 2]

Runs the input's relax command (mode dynamic) for its first `--start` load
steps once and writes a restart there (in a scratch copy of inputs/), then
continues it for `--steps` load steps with every `check N` of `--checks`,
every `screen` of `--screens` (the fracture fixes' keyword) and every `damp D`
of `--damps` (the relax command's), in turn, `--repeat` times.  The continuation is the input with `read_restart` for its
data file, without what the restart holds (pair style and coefficients) and
without its dumps.  Prints per row: the median wall time of the continuation
(LAMMPS' own timer around the relax command), its force evaluations, bond
checks, screened checks and the share of their bonds they evaluated, broken
bonds, and the wall time over the first row's.  Rows with the same `check`
and `damp` break the same bonds (screening decides the same bonds); a
warning says so if not.
"""

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from pydriver import lammps_env, lmp_command  # noqa: E402

RELAX = re.compile(r"^peri/unsat/relax\s+(\d+)\s+(.*)$", re.M)
SUMMARY = re.compile(r"peri/unsat/relax: \d+ load steps, (\d+) passes, .*?(\d+) force "
                     r"evaluations .*?(\d+) bonds broken")
SCREENED = re.compile(r"mode dynamic: (\d+) bond checks screened, evaluating ([\d.]+) %")
WALL = re.compile(r"^RELAX_WALL ([\d.eE+-]+)", re.M)
# what the continuation leaves out: set by the restart, or output
DROPPED = ("dimension", "boundary", "pair_style", "pair_coeff", "shell", "run", "write_dump",
           "thermo_style")


def positive_ints(text, what):
    try:
        vals = [int(v) for v in text.split(",") if v]
    except ValueError:
        vals = []
    if not vals or min(vals) < 1:
        raise SystemExit(f"check_cost: {what} '{text}' must be comma-separated integers >= 1")
    return vals


def lammps(workdir, name, nprocs):
    p = subprocess.run(lmp_command(nprocs) + ["-in", name, "-nocite", "-log", "none"],
                       cwd=workdir, env=lammps_env(), capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"check_cost: {name} failed:\n" + p.stdout[-2000:] + p.stderr[-1000:])
    return p.stdout


def damp_values(text):
    try:
        vals = [float(v) for v in text.split(",") if v]
    except ValueError:
        vals = []
    if not vals or not all(0.0 < v <= 1.0 for v in vals):
        raise SystemExit(f"check_cost: --damps '{text}' must be comma-separated numbers in (0, 1]")
    return vals


def continuation(text, steps, check, screen, damp):
    """The input from start.restart: its set-up without the restart's part,
    its fixes (fracture fixes with `screen`) and `steps` load steps with
    `check` and `damp`."""
    m = RELAX.search(text)
    keywords = re.sub(r"\s+every\s+.*$", "", m.group(2))    # no dumps
    keywords = re.sub(r"\s+check\s+\S+", "", keywords) + f" check {check}"
    keywords = re.sub(r"\s+damp\s+\S+", "", keywords) + f" damp {damp:g}"
    out = []
    for line in text[:m.start()].splitlines():
        word = line.split()[0] if line.split() else ""
        if word in DROPPED:
            continue
        if "read_data" in line:
            line = "read_restart start.restart"
        elif re.search(r"\speri/unsat/fracture\s", line):
            line = line.split("#")[0].rstrip() + f" screen {screen}"
        out.append(line)
    out += ["variable t0 timer",
            f"peri/unsat/relax {steps} {keywords}",
            "variable t1 timer",
            'print "RELAX_WALL $(v_t1 - v_t0)"']
    return "\n".join(out) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--input", default="inputs/disc.in")
    ap.add_argument("--start", type=int, default=40, help="load steps before the restart")
    ap.add_argument("--steps", type=int, default=3, help="load steps timed after it")
    ap.add_argument("--checks", default="10,5,3")
    ap.add_argument("--screens", default="no,yes")
    ap.add_argument("--damps", default="1")
    ap.add_argument("--nprocs", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args(argv)
    checks = positive_ints(args.checks, "--checks")
    damps = damp_values(args.damps)
    screens = [s for s in args.screens.split(",") if s]
    if not screens or any(s not in ("yes", "no") for s in screens):
        raise SystemExit(f"check_cost: --screens '{args.screens}' must be yes and/or no")
    for what, v in (("--start", args.start), ("--steps", args.steps), ("--nprocs", args.nprocs),
                    ("--repeat", args.repeat)):
        if v < 1:
            raise SystemExit(f"check_cost: {what} {v} must be >= 1")
    src = (ROOT / args.input).resolve()
    text = src.read_text()
    m = RELAX.search(text)
    if not m or not re.search(r"\bmode\s+dynamic\b", m.group(2)):
        raise SystemExit(f"check_cost: no 'peri/unsat/relax N mode dynamic ...' line in {src}")

    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp) / "inputs"
        shutil.copytree(src.parent, work, ignore=shutil.ignore_patterns("dumps", "*.vtk"))
        first = text[:m.start()] + f"peri/unsat/relax {args.start} {m.group(2)}\n" \
            "write_restart start.restart\n"
        (work / "start.in").write_text(first)
        print(f"check_cost: load steps 1-{args.start} of {args.input} ...", file=sys.stderr,
              flush=True)
        lammps(work, "start.in", args.nprocs)
        cases = [(c, s, d) for c in checks for s in screens for d in damps]
        for check, screen, damp in cases:
            (work / f"c{check}{screen}d{damp:g}.in").write_text(
                continuation(text, args.steps, check, screen, damp))
        for rep in range(args.repeat):
            for check, screen, damp in cases:
                print(f"\rrun {rep + 1}/{args.repeat}: check {check:<3} screen {screen:<3} "
                      f"damp {damp:<5g}", end="", file=sys.stderr, flush=True)
                out = lammps(work, f"c{check}{screen}d{damp:g}.in", args.nprocs)
                s, sc, w = SUMMARY.search(out), SCREENED.search(out), WALL.search(out)
                if not (s and sc and w):
                    raise SystemExit("check_cost: no relax summary or timer in the output")
                rows.setdefault((check, screen, damp), []).append(
                    (float(w.group(1)), int(s.group(2)), int(s.group(1)), int(sc.group(1)),
                     float(sc.group(2)), int(s.group(3))))
        print(file=sys.stderr)

    base = float(np.median([r[0] for r in next(iter(rows.values()))]))
    print(f"{args.input}: load steps {args.start + 1}-{args.start + args.steps} from a restart, "
          f"{args.nprocs} rank(s), median of {args.repeat} runs per row, rows in turn")
    print(f"{'check':>5} {'screen':>6} {'damp':>5} {'wall s':>8} {'fevals':>7} {'checks':>6} "
          f"{'screened':>8} {'bonds %':>7} {'broken':>7} {'vs first':>8}")
    for (check, screen, damp), rs in rows.items():
        t = float(np.median([r[0] for r in rs]))
        _, fe, nc, ns, share, nb = rs[0]
        print(f"{check:>5} {screen:>6} {damp:>5g} {t:8.2f} {fe:7d} {nc:6d} {ns:8d} {share:7.1f} "
              f"{nb:7d} {t / base:8.2f}")
    for check in checks:
        for damp in damps:
            broken = {rs[0][5] for (c, _, d), rs in rows.items() if c == check and d == damp}
            if len(broken) > 1:
                print(f"warning: check {check}, damp {damp:g}: the screens broke different "
                      f"numbers of bonds: {sorted(broken)}")


if __name__ == "__main__":
    main()
