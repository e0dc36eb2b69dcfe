"""Water crossing the open cracks of a drying disc: the liquid flux through intact
soil-soil bonds whose ends lie on the two sides of a crack.

    .venv/bin/python benchmarks/flow_across_cracks.py RUNDIR [RUNDIR ...] [--steps 150,200]

Reads finished run directories of a disc scene with fix peri/unsat/flow (e.g.
`python -m pydriver sweep inputs/disc_drying.toml -p geometry.diameter=0.05 -p
geometry.points=3675 -n 1`) and prints, per run and dumped load step:
- the bond flux of the flow fix, |q_ij| = kappa_ij kr_ij |s_i - s_j| V_i V_j / r0^2
  (doc/fix_peri_unsat_flow.md; kappa_i = 6 k / sum_j V_j over the intact bonds,
  kr the van Genuchten-Mualem relative permeability, the mean of the two ends),
  summed over the intact soil-soil bonds (m^3/s);
- the part of it carried by bonds across a crack: bonds whose two ends lie in
  different cells of the top-view crack image (the cells of the post-processing,
  doc/postprocessing.md), as a share of the sum and as a count of bonds;
- the part carried by bridging bonds: intact soil-soil bonds whose ends have
  slid past each other across the bond by more than gamma_c r0 (gamma_c: the
  shipped disc's tangential criterion, --gamma), i.e. |d - (d.n) n| > gamma_c r0
  with d = R^T (y_j - y_i) - (1 - P)(x_j - x_i), P the mean free-shrinkage
  strain of the two ends and R the rotation of the mean nonlocal deformation
  gradient of the two ends: the criterion of fix peri/unsat/fracture, with F
  from the intact soil-soil bonds only (the dumps hold no container points);
- the same for bonds between different pieces of the intact-bond graph (zero by
  construction).
A bond across a crack of the image may pass under a crack that has not reached
the base; a bridging bond spans an opening.  The flux is the model's (the
points' suction and the intact bonds of the dump).
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from pydriver import post  # noqa: E402
from pydriver.lammpsio import bond_files, dump_files, frame, read_data, read_local  # noqa: E402
from pydriver.scene import Scene  # noqa: E402
from pydriver.units import LENGTH, PRESSURE, VOLUME  # noqa: E402


def scene_of(run: Path) -> Scene:
    for f in run.glob("*.json"):
        rec = json.loads(f.read_text())
        if f.name != "result.json" and isinstance(rec, dict) and "scene" in rec:
            return Scene(rec["scene"], str(f))
    raise SystemExit(f"{run}: no scene record (not a run directory of the driver)")


def relative_permeability(s, sa, n):
    """van Genuchten-Mualem kr(s) with Se = (1 + (s/sa)^n)^-m, m = 1 - 1/n."""
    m = 1.0 - 1.0 / n
    se = (1.0 + (np.maximum(s, 0.0) / sa) ** n) ** (-m)
    return np.sqrt(se) * (1.0 - (1.0 - se ** (1.0 / m)) ** m) ** 2


def bond_fluxes(scene, ids, suction, volume, bonds, r0, intact):
    """|q_ij| of every bond (0 for broken ones), SI."""
    mat = scene["material"]
    k = scene.flow_parameters()["mobility"]
    pos = {t: i for i, t in enumerate(ids)}
    i = np.array([pos[t] for t in bonds[:, 0]])
    j = np.array([pos[t] for t in bonds[:, 1]])
    vsum = np.zeros(len(ids))
    np.add.at(vsum, i[intact], volume[j[intact]])
    np.add.at(vsum, j[intact], volume[i[intact]])
    kappa = np.where(vsum > 0, 6.0 * k / np.where(vsum > 0, vsum, 1.0), 0.0)
    kr = relative_permeability(suction, mat["vg_sa"], mat["vg_n"])
    q = (0.5 * (kappa[i] + kappa[j]) * 0.5 * (kr[i] + kr[j]) * np.abs(suction[i] - suction[j])
         * volume[i] * volume[j] / r0 ** 2)
    return np.where(intact, q, 0.0), i, j


def bond_rotations(scene, n, i, j, xi, eta, r0, volume, intact):
    """Per bond the rotation R of the mean of its ends' nonlocal deformation
    gradients F = (sum w eta xi^T)(sum w xi xi^T)^-1 over intact bonds, w =
    omega(r0) V_partner (the plugin's influence; identity where F is undefined)."""
    kind = scene["material"]["influence"]
    delta = scene["material"]["horizon"]
    om = {"inverse": 1.0 / r0, "unit": np.ones_like(r0)}.get(kind, np.exp(-(r0 / delta) ** 2))
    K = np.zeros((n, 3, 3))
    N = np.zeros((n, 3, 3))
    for a, b, sign in ((i, j, 1.0), (j, i, -1.0)):
        w = np.where(intact, om * volume[b], 0.0)
        np.add.at(K, a, w[:, None, None] * np.einsum("bi,bj->bij", xi, xi))
        np.add.at(N, a, w[:, None, None] * np.einsum("bi,bj->bij", sign * eta, sign * xi))
    ok = np.abs(np.linalg.det(K)) > 1e-12 * np.einsum("nii->n", K) ** 3
    F = np.tile(np.eye(3), (n, 1, 1))
    F[ok] = N[ok] @ np.linalg.inv(K[ok])
    U, _, Vt = np.linalg.svd(0.5 * (F[i] + F[j]))
    R = U @ Vt
    flip = np.linalg.det(R) < 0
    U[flip, :, -1] *= -1
    R[flip] = U[flip] @ Vt[flip]
    return R


def report(run: Path, steps, gamma):
    scene = scene_of(run)
    if scene.kind != "disc" or not scene["flow"]["enabled"]:
        raise SystemExit(f"{run}: a disc scene with flow is needed ({scene.kind})")
    name = scene.name
    files = dump_files(run, name)
    bfiles, bref = bond_files(run, name)
    ref = read_local(bref)
    bonds, r0 = ref[:, :2].astype(int), ref[:, 2] / LENGTH
    data = read_data(run / f"{name}.data")
    X0 = frame(files[0])
    ids = X0["id"]
    vol = dict(zip(data["id"].astype(int), data["volume"] / VOLUME))
    volume = np.array([vol[t] for t in ids])
    radius = scene["geometry"]["diameter"] / 2
    settings = post.CrackSettings.of(scene)
    keyset = {(a, b): n for n, (a, b) in enumerate(map(tuple, np.sort(bonds, 1)))}
    print(f"{run.name} (shear {scene['fracture']['soil']['shear']:g})")
    K = scene.bulk_shear()[0]
    mat = scene["material"]
    print(f"{'step':>5} {'suction kPa':>11} {'sum |q| m3/s':>13} {'across cracks':>13} "
          f"{'bonds':>6} {'bridging':>9} {'bonds':>6} {'across pieces':>13}   (gamma {gamma:g})")
    for k in steps or [max(files)]:
        fr = frame(files[k])
        s = fr["suction"] / PRESSURE * 1.0           # kPa in the dump -> Pa
        intact = np.ones(len(bonds), bool)
        broken = read_local(bfiles[k])[:, :2].astype(int) if k in bfiles else np.zeros((0, 2), int)
        for a, b in np.sort(broken, 1):
            n = keyset.get((a, b))
            if n is not None:
                intact[n] = False
        q, i, j = bond_fluxes(scene, ids, s, volume, bonds, r0, intact)
        X = X0["x"] / LENGTH
        crack, domain, pixel = post.disc_crack_image(X, fr["damage"], radius, settings)
        from skimage.measure import label
        cells = label(domain & ~crack, connectivity=1)
        col = np.clip(((X[:, 0] + radius) / pixel).astype(int), 0, cells.shape[1] - 1)
        row = np.clip(((X[:, 1] + radius) / pixel).astype(int), 0, cells.shape[0] - 1)
        cell = cells[row, col]
        across = intact & (cell[i] > 0) & (cell[j] > 0) & (cell[i] != cell[j])
        pieces = post.intact_components(ids, bonds, bonds[~intact])[0]
        apart = intact & (pieces[i] != pieces[j])
        Y = fr["x"] / LENGTH
        se = 1.0 / (1.0 + (s / mat["vg_sa"]) ** mat["vg_n"]) ** (1.0 - 1.0 / mat["vg_n"])
        P = se * s / (3.0 * K)                              # free-shrinkage strain
        xi = X[j] - X[i]
        R = bond_rotations(scene, len(ids), i, j, xi, Y[j] - Y[i], r0, volume, intact)
        dd = (np.einsum("bki,bk->bi", R, Y[j] - Y[i])
              - (1.0 - 0.5 * (P[i] + P[j]))[:, None] * xi)
        n = xi / np.linalg.norm(xi, axis=1)[:, None]
        tang = np.linalg.norm(dd - np.sum(dd * n, axis=1)[:, None] * n, axis=1)
        bridging = intact & (tang > gamma * r0)
        total = q.sum()
        share = lambda m: q[m].sum() / total if total else 0.0          # noqa: E731
        print(f"{k:>5} {s.mean() / 1e3:>11.4g} {total:>13.4g} {share(across):>13.3%} "
              f"{int(across.sum()):>6} {share(bridging):>9.3%} {int(bridging.sum()):>6} "
              f"{share(apart):>13.3%}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--steps", default="", help="dumped load steps (default: the last)")
    ap.add_argument("--gamma", type=float, default=None,
                    help="tangential strain of a bridging bond (default: inputs/disc.toml's "
                         "fracture.soil.shear)")
    args = ap.parse_args(argv)
    steps = [int(v) for v in args.steps.split(",") if v]
    gamma = args.gamma
    if gamma is None:
        from pydriver.scene import load
        gamma = load(ROOT / "inputs" / "disc.toml")["fracture"]["soil"]["shear"]
    for run in args.runs:
        report(Path(run), steps, gamma)


if __name__ == "__main__":
    main()
