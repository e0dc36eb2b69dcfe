"""Speed vs accuracy of the load-stepping modes on inputs/restrained_bar.in.

    .venv/bin/python benchmarks/bench_load_stepping.py

For staggered mode with the default sequential band (0.01), with all bonds
past their criterion broken at once (band 1), and single mode, and for 25 and
50 load steps, prints force evaluations (total, per load step), passes, bonds
broken, wall time, and how many points' damage differs from the reference
(staggered, band 0.01, 50 steps).  Machine-independent: force evaluations.
"""

import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from lmp_helpers import read_dump, relax_table, run_lmp  # noqa: E402

BASE = (ROOT / "inputs" / "restrained_bar.in").read_text()


def variant(mode, band, steps):
    t = BASE.replace("suction/ramp 0.0 100.0 50", f"suction/ramp 0.0 100.0 {steps}")
    t = t.replace("peri/unsat/fracture pair", f"peri/unsat/fracture sequential {band} pair")
    t = re.sub(r"peri/unsat/relax 50 every .*", f"peri/unsat/relax {steps} mode {mode}", t)
    return t + "write_dump soil custom final.dump id x y z c_pa[5] modify format float %.17g\n"


def main():
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for steps in (50, 25):
            for mode, band in (("staggered", 0.01), ("staggered", 1.0), ("single", 1.0)):
                t0 = time.time()
                p = run_lmp(variant(mode, band, steps), Path(tmp))
                wall = time.time() - t0
                assert p.returncode == 0, p.stdout[-2000:]
                tab = relax_table(p.stdout)
                d = read_dump(Path(tmp) / "final.dump")
                rows.append((mode, band, steps, sum(r["fevals"] for r in tab),
                             sum(r["passes"] for r in tab), tab[-1]["total"], wall, d["c_pa[5]"]))
    ref = rows[0][7]
    print(f"{'mode':>10} {'band':>5} {'steps':>5} {'fevals':>8} {'fevals/step':>11} {'passes':>6} "
          f"{'broken':>7} {'wall s':>7} {'points off ref':>14}")
    for mode, band, steps, fe, pa, br, wall, dmg in rows:
        off = int(np.sum(np.abs(dmg - ref) > 1e-12))
        print(f"{mode:>10} {band:>5} {steps:>5} {fe:>8} {fe / steps:>11.1f} {pa:>6} {br:>7} "
              f"{wall:>7.2f} {off:>14}")


if __name__ == "__main__":
    main()
