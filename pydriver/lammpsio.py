"""LAMMPS files of a run, read and written in one place.

- the peri data file of a scene (`write_data`; units micro, see pydriver.units);
- the per-atom soil dumps and the bond dumps (`local`) the driver's inputs write,
  read with our own text reader in full double precision, positions as written
  (`read_dump`, `read_local`, `frame`, `dump_files`, `bond_files`);
- the same dumps as an MDAnalysis Universe (`universe`), for users who analyse
  runs with MDAnalysis: per-atom damage and suction in `ts.data`, the
  reference positions in frame 0.  MDAnalysis stores positions in float32 and
  from the box's lower corner; the driver's metrics use the float64 reader
  (doc/postprocessing.md gives what float32 costs).
The per-load-step table of the relax command has its own reader,
pydriver.relax_table.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .units import DENSITY, LENGTH, VOLUME

# the soil dump's columns as the input writer asks for them: damage, suction
DUMP_COLUMNS = "id type x y z c_pa[5] c_pa[1]"
DUMP_EXTRA = ("c_pa[5]", "c_pa[1]")


def write_data(path: Path, geom, scene):
    X = geom.X * LENGTH
    V = geom.V * VOLUME
    rho = scene["material"]["density"] * DENSITY
    lo, hi = geom.box[:, 0] * LENGTH, geom.box[:, 1] * LENGTH
    lines = [f"peri-unsat scene {scene.name} (units micro: um, um^3, pg/um^3)", "",
             f"{len(X)} atoms", "4 atom types", ""]
    for k, ax in enumerate("xyz"):
        lines.append(f"{lo[k]:.10g} {hi[k]:.10g} {ax}lo {ax}hi")
    lines += ["", "Atoms # peri", ""]
    lines += [f"{i} {t} {v:.12g} {rho:.6g} {p[0]:.12g} {p[1]:.12g} {p[2]:.12g}"
              for i, (t, v, p) in enumerate(zip(geom.types, V, X), start=1)]
    Path(path).write_text("\n".join(lines) + "\n")


def read_data(path):
    """The atoms of a data file write_data wrote: dict column -> array sorted by
    id (id, type, volume, density, x, y, z; units micro)."""
    lines = Path(path).read_text().splitlines()
    start = lines.index("Atoms # peri") + 2
    body = []
    for ln in lines[start:]:
        if not ln.strip():
            break
        body.append(ln)
    data = np.loadtxt(body, ndmin=2)
    data = data[np.argsort(data[:, 0])]
    return {c: data[:, k] for k, c in enumerate(("id", "type", "volume", "density", "x", "y", "z"))}


def read_dump(path):
    """Last frame of a LAMMPS text dump: dict column -> array sorted by id."""
    lines = Path(path).read_text().splitlines()
    start = max(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS"))
    cols = lines[start].split()[2:]
    data = np.loadtxt(lines[start + 1:], ndmin=2)
    data = data[np.argsort(data[:, cols.index("id")])]
    return {c: data[:, k] for k, c in enumerate(cols)}


def read_local(path):
    """Entries of the last frame of a LAMMPS local dump (write_dump local), without
    the index column: an (n, k) array (n may be 0)."""
    lines = Path(path).read_text().splitlines()
    start = max(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ENTRIES"))
    k = len(lines[start].split()) - 3
    body = [ln for ln in lines[start + 1:] if ln.strip()]
    if not body:
        return np.zeros((0, k))
    return np.loadtxt(body, ndmin=2)[:, 1:]


def _numbered(rundir, prefix):
    """{load step: path} of dumps/<prefix>.<step>.dump of a run."""
    out = {}
    for p in Path(rundir, "dumps").glob(f"{prefix}.*.dump"):
        m = re.fullmatch(rf"{re.escape(prefix)}\.(\d+)\.dump", p.name)
        if m:
            out[int(m.group(1))] = p
    return dict(sorted(out.items()))


def bond_files(rundir, name):
    """{load step: path} of the broken-bond dumps of a run, and the reference bond list."""
    ref = Path(rundir, "dumps", f"{name}.bonds.dump")
    return _numbered(rundir, f"{name}.broken"), (ref if ref.exists() else None)


def dump_files(rundir, name):
    """{load step: path} of the soil dumps of a run."""
    return _numbered(rundir, name)


def frame(path):
    d = read_dump(path)
    return {"id": d["id"].astype(int), "x": np.c_[d["x"], d["y"], d["z"]],
            "damage": d["c_pa[5]"], "suction": d.get("c_pa[1]")}


def universe(rundir, name: str | None = None):
    """The soil dumps of a run as an MDAnalysis Universe (topology and
    frames from the dumps; load step k is the frame of dumps/<name>.k.dump,
    in order; per-atom damage and suction (kPa) in ts.data["c_pa[5]"] and
    ts.data["c_pa[1]"]).  Positions are float32, in um, from the box's lower
    corner (MDAnalysis' convention for LAMMPS dumps)."""
    import warnings

    import MDAnalysis as mda

    rundir = Path(rundir)
    if name is None:
        names = sorted({p.name.split(".")[0] for p in (rundir / "dumps").glob("*.0000.dump")})
        if len(names) != 1:
            raise FileNotFoundError(f"{rundir}/dumps: expected one <name>.0000.dump, found "
                                    f"{names or 'none'}; pass the scene name")
        name = names[0]
    files = [str(p) for p in dump_files(rundir, name).values()]
    if not files:
        raise FileNotFoundError(f"{rundir}/dumps: no {name}.<step>.dump")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)      # "no dt information"
        return mda.Universe(files[0], files, topology_format="LAMMPSDUMP", format="LAMMPSDUMP",
                            additional_columns=list(DUMP_EXTRA),
                            lammps_coordinate_convention="unscaled", dt=1.0)
