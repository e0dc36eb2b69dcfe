"""Calibration sweep of the paper bar's critical stretch (doc/scenes.md, the
table with the paper's retention curve): every point runs the full bar
protocol with the paper's n = 2, glue-strip notches, no scatter and staggered
load stepping (the bar as shipped before its calibration); the end-wall
adhesion stretch is half the soil's.

    .venv/bin/python benchmarks/calibrate_bar.py [s_c ...]      (default 1e-4 1.2e-4)

Prints one row per run from sweeps/bar_calibration/results.csv.
"""

import sys

from pydriver import sweep
from pydriver.scene import load

values = [float(v) for v in sys.argv[1:]] or [1.0e-4, 1.2e-4]
PAPER_BAR = {"material.vg_n": 2.0, "container.notch_style": "strip", "fracture.soil.scatter": "none",
             "solver.mode": "staggered", "solver.ftol_pass": 1e-5, "output.dump_every": 10}
points = [{**PAPER_BAR, "fracture.soil.energy": 0.0, "fracture.soil.critical_stretch": sc,
           "fracture.wall.critical_stretch": sc / 2} for sc in values]
rows = sweep.run_sweep(load("inputs/bar.toml"), points, "sweeps/bar_calibration", jobs=2)
print(f"{'s_c':>10} {'broken':>8} {'primary':>8} {'secondary':>9} {'first break (kPa)':>18} {'wall s':>8}")
for r in rows:
    fb = r.get("suction_first_break_Pa")
    print(f"{r['fracture.soil.critical_stretch']:>10.3g} {r['bonds_broken']:>8} {r.get('final_primary', 0):>8} "
          f"{r.get('final_secondary', 0):>9} {fb / 1e3 if fb else float('nan'):>18.4g} {r['wall_time_s']:>8.0f}")
