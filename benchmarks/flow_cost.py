"""What drying costs: fix peri/unsat/flow against the mechanics of the same load steps.

Runs the first N load steps of inputs/bar_drying.toml (the bar drying from its
top; same time per load step) on one rank and prints, per load step, the
force evaluations of the mechanics, the flow's sub-steps, the wall time in
the flow against the whole run, and for both parts the bond visits per second
(flow: sub-steps x bonds; mechanics: force evaluations x bonds).  Reported
as ratios and counts, not as absolute times.

    .venv/bin/python benchmarks/flow_cost.py [--steps N]
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from pydriver import inputs, lammps_env, lmp_command, relax_table  # noqa: E402
from pydriver.scene import load  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=30)
    args = ap.parse_args(argv)
    base = load(REPO / "inputs" / "bar_drying.toml")
    per_step = base.flow_parameters()["step_time"]
    scene = base.with_params({"loading.steps": args.steps,
                              "loading.duration": per_step * args.steps,
                              "output.dump_every": args.steps,
                              "output.map_steps": [args.steps]})
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        inputs.write(scene, d)
        inp = d / f"{scene.name}.in"
        inp.write_text(inp.read_text() + 'print "FLOWCOST $(f_flow[6]) $(f_flow[7])"\n')
        t0 = time.time()
        p = subprocess.run(lmp_command(1) + ["-in", inp.name, "-log", "log.lammps", "-nocite"],
                           cwd=d, env=lammps_env(), capture_output=True, text=True)
        wall = time.time() - t0
        if p.returncode:
            sys.exit(p.stdout[-3000:])
        rows = relax_table.read(p.stdout)
        bonds = int(re.search(r"built bond families: (\d+) bonds", p.stdout).group(1))
        m = re.findall(r"^FLOWCOST (\S+) (\S+)$", p.stdout, re.M)
        sub, flow_s = float(m[-1][0]), float(m[-1][1])
    fevals = sum(r["fevals"] for r in rows)
    n = len(rows)
    mech_s = wall - flow_s
    print(f"bar_drying, first {n} load steps of {per_step:.4g} s each, 1 rank, {bonds} bonds")
    print(f"{'':34} {'flow':>12} {'mechanics':>12}")
    print(f"{'per load step: sub-steps / fevals':34} {sub / n:12.1f} {fevals / n:12.1f}")
    print(f"{'share of the wall time':34} {flow_s / wall:12.3f} {mech_s / wall:12.3f}")
    print(f"{'bond visits per second (1 core)':34} {sub * bonds / flow_s:12.3g} "
          f"{fevals * bonds / mech_s:12.3g}")
    print(f"flow / mechanics wall time: {flow_s / mech_s:.3f}")


if __name__ == "__main__":
    main()
