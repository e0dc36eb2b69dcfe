"""What the tests build and share: LAMMPS inputs and point clouds (the plugin
through the Python module on one rank, or through the venv's `lmp` on any
number), scenes and driver calls, and the checks several test files make.
Layers: tests/python (no LAMMPS), tests/plugin (LAMMPS and the plugin),
tests/scene (driver runs of scenes)."""

from __future__ import annotations

import os
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from pydriver import lammps_env, lmp_command, open_lammps
from pydriver.relax_table import read as relax_table_rows
from pydriver.scene import load

REPO = Path(__file__).resolve().parent.parent
DATA = REPO / "tests" / "data"
INPUTS = REPO / "inputs"
DOC = REPO / "doc"
TINY = DATA / "tiny_bar.toml"

SUCTION_FIX = "PERI_UNSAT_SUCTION"   # the per-atom suction (a dumpable per-atom vector)


PERI_HEAD = """units {units}
boundary m m m
atom_style peri
atom_modify map array
read_data {data}
pair_style peri/unsat
pair_coeff * * {coeff}
"""


def peri_head(coeff, units="si", data="points.data"):
    """Input preamble: a peri point cloud from a data file with one peri/unsat material."""
    return PERI_HEAD.format(units=units, data=data, coeff=coeff)


def box_command(X, margin):
    lo = X.min(0) - margin
    hi = X.max(0) + margin
    return "region box block {} {} {} {} {} {} units box".format(lo[0], hi[0], lo[1], hi[1], lo[2], hi[2])


class PeriSystem:
    """Points X (reference) with volumes V in a fresh LAMMPS instance."""

    def __init__(self, X, V, pair_style="peri/unsat", coeffs=("* * 4.9e7 1.88e7 0.003",),
                 types=None, ntypes=1, lattice=None, newton="on", margin=None, units="si",
                 threads=None):
        X = np.asarray(X, float)
        self.n = len(X)
        # threads: the OPENMP package's thread count (-pk omp N), for peri/unsat/omp
        self.lmp = open_lammps(None if threads is None else
                               ["-log", "none", "-screen", "none", "-nocite", "-pk", "omp", str(threads)])
        margin = margin if margin is not None else 0.5 * np.ptp(X, 0).max() + 1e-3
        cmds = [f"units {units}", "dimension 3", "boundary m m m", "atom_style peri",
                "atom_modify map array", f"newton {newton}"]
        if lattice:
            cmds.append(f"lattice sc {lattice}")
        cmds += [box_command(X, margin), f"create_box {ntypes} box"]
        self.lmp.commands_list(cmds)
        types = np.ones(self.n, int) if types is None else np.asarray(types, int)
        ids = np.arange(1, self.n + 1)
        self.lmp.create_atoms(self.n, ids.tolist(), types.tolist(), X.ravel().tolist())
        self._order()
        vfrac = self.lmp.numpy.extract_atom("vfrac")
        vfrac[: self.n] = np.asarray(V, float)[self.idx]
        self.lmp.commands_list([f"pair_style {pair_style}"] + [f"pair_coeff {c}" for c in coeffs]
                               + ["thermo_style custom step pe press fnorm", "thermo_modify format float %.17g"])

    def _order(self):
        ids = self.lmp.numpy.extract_atom("id")[: self.n]
        self.idx = ids - 1          # local slot k holds atom idx[k]

    def command(self, *cmds):
        self.lmp.commands_list(list(cmds))

    def set_positions(self, Y):
        self._order()
        x = self.lmp.numpy.extract_atom("x")
        x[: self.n] = np.asarray(Y, float)[self.idx]

    def set_suction(self, s):
        self._order()
        suc = self.lmp.numpy.extract_fix(SUCTION_FIX, 1, 1)   # LMP_STYLE_ATOM, LMP_TYPE_VECTOR
        suc[: self.n] = np.broadcast_to(np.asarray(s, float), (self.n,))[self.idx]

    def positions(self):
        self._order()
        out = np.empty((self.n, 3))
        out[self.idx] = self.lmp.numpy.extract_atom("x")[: self.n]
        return out

    def evaluate(self):
        """run 0; return (E, F) ordered by atom id."""
        self.lmp.command("run 0")
        self._order()
        F = np.empty((self.n, 3))
        F[self.idx] = self.lmp.numpy.extract_atom("f")[: self.n]
        return self.lmp.get_thermo("pe"), F

    def close(self):
        self.lmp.close()


def write_data(path: Path, X, V, types=None, ntypes=1, margin=1e-3, density=1800.0,
               bounds=None):
    """LAMMPS data file for atom_style peri: id type volume density x y z; the box
    is the points' extent plus margin, or bounds [(lo, hi)] * 3 (periodic
    directions need exact bounds)."""
    X = np.asarray(X, float)
    types = np.ones(len(X), int) if types is None else np.asarray(types, int)
    lo, hi = X.min(0) - margin, X.max(0) + margin
    if bounds is not None:
        lo, hi = np.array([b[0] for b in bounds]), np.array([b[1] for b in bounds])
    lines = ["peri-unsat test points", "", f"{len(X)} atoms", f"{ntypes} atom types", ""]
    for k, ax in enumerate("xyz"):
        lines.append(f"{float(lo[k])!r} {float(hi[k])!r} {ax}lo {ax}hi")
    lines += ["", "Atoms # peri", ""]
    for i, (p, v, t) in enumerate(zip(X, V, types), start=1):
        lines.append(f"{i} {int(t)} {float(v)!r} {density} {float(p[0])!r} {float(p[1])!r} {float(p[2])!r}")
    Path(path).write_text("\n".join(lines) + "\n")


def run_lmp(input_text: str, cwd: Path, nprocs: int = 1, name="in.test", timeout=600):
    """Run the venv's `lmp` on an input; returns CompletedProcess (stdout+stderr merged)."""
    cwd = Path(cwd)
    (cwd / name).write_text(input_text)
    cmd = lmp_command(nprocs) + ["-in", name, "-nocite"]
    return subprocess.run(cmd, cwd=cwd, env=lammps_env(), stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True, timeout=timeout)


def read_dump(path: Path):
    """Read a LAMMPS text dump (last frame): dict column -> array sorted by id."""
    lines = Path(path).read_text().splitlines()
    start = max(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS"))
    cols = lines[start].split()[2:]
    data = np.array([[float(v) for v in ln.split()] for ln in lines[start + 1:] if ln.strip()])
    data = data[np.argsort(data[:, cols.index("id")])]
    return {c: data[:, k] for k, c in enumerate(cols)}


def irregular_cloud(n_side=7, spacing=1e-3, jitter=0.25, seed=0):
    """Jittered cubic cloud with random volumes around spacing^3."""
    rng = np.random.default_rng(seed)
    g = np.arange(n_side) * spacing
    X = np.array(np.meshgrid(g, g, g, indexing="ij")).reshape(3, -1).T
    X = X + rng.uniform(-jitter, jitter, X.shape) * spacing
    V = spacing**3 * rng.uniform(0.6, 1.4, len(X))
    return X, V


def relax_table(text):
    """Rows of the per-load-step table printed by peri/unsat/relax."""
    return relax_table_rows(text)


def dump_columns(text, cwd, dump, cols, nprocs=1, name="in.test"):
    """Run an input on nprocs ranks; the columns `cols` of its dump as an (n, k) array."""
    p = run_lmp(text, cwd, nprocs=nprocs, name=name)
    assert p.returncode == 0, p.stdout[-3000:]
    d = read_dump(Path(cwd) / dump)
    return np.c_[tuple(d[c] for c in cols)]


# --- small soil blocks on a 1 mm lattice, units micro (um, kPa, nN) -------------

MICRO_K, MICRO_G = 4.9e4, 1.88e4        # kPa: E = 50 MPa, nu = 0.33

MICRO_LATTICE = """units micro
boundary m m m
atom_style peri
atom_modify map array
lattice sc 1000.0
"""

def soil_and_container(name):
    """Type 1 soil (1 mm cells, E = 50 MPa, nu = 0.33) and a fixed type 2
    container group `name` bonded to it; with contact."""
    return f"""group soil type 1
group {name} type 2
set group all volume 1.0e9
set group all density 1.8
pair_style peri/unsat contact 2.5e-8 750.0
pair_coeff 1 1 {MICRO_K} {MICRO_G} 3015.0 20.0 2.0 0.0 1.0
pair_coeff 2 2 {MICRO_K} {MICRO_G} 3015.0
pair_coeff 1 2 3015.0
neighbor 300.0 bin
fix {name}fix {name} setforce 0.0 0.0 0.0
"""


def bar_input(nx=16, ny=3, nz=2, bed=True, nsteps=20, smax=100.0, g0=2.0, mode="staggered",
              extra_before="", extra_after="", relax_steps=None, dump="out.dump"):
    """Soil block nx*ny*nz at 1 mm spacing; optional fixed bed (two layers,
    type 2) bonded to it by unbreakable adhesion bonds."""
    soil = f"region soil block 0 {nx - 0.5} 0 {ny - 0.5} 0 {nz - 0.5}\ncreate_atoms 1 region soil\n"
    bedtxt = (f"region bed block 0 {nx - 0.5} 0 {ny - 0.5} -2.2 -0.5\ncreate_atoms 2 region bed\n"
              if bed else "")
    relax_steps = nsteps if relax_steps is None else relax_steps
    return MICRO_LATTICE + f"""region box block -0.5 {nx + 0.5} -0.5 {ny + 0.5} -3.5 {nz + 1.5}
create_box 2 box
{soil}{bedtxt}{soil_and_container("bed")}{extra_before}fix dry soil suction/ramp 0.0 {smax} {nsteps}
fix crack all peri/unsat/fracture pair 1 1 energy {g0} pair 1 2 energy off stretch off
compute pa all peri/unsat/atom
peri/unsat/relax {relax_steps} mode {mode}
{extra_after}write_dump soil custom {dump} id x y z c_pa[5] modify format float %.17g
"""


# --- builders shared by the test files -------------------------------------------------

def crack_set(path):
    """Damage ordered by lattice site (atom ids depend on the rank count)."""
    d = read_dump(path)
    site = np.round(np.c_[d["x"], d["y"], d["z"]] / 1000.0).astype(int)
    order = np.lexsort(site.T[::-1])
    return d["c_pa[5]"][order]


def notched_bar_input(nsteps=20, smax=100.0, g0=8.0, relax_steps=None, extra_after="",
                      dump="out.dump", fracture_extra=""):
    """A 16 x 3 x 3 mm soil bar held at both ends by fixed walls (type 2,
    unbreakable adhesion), a 1 mm notch across the top at mid-length."""
    relax_steps = nsteps if relax_steps is None else relax_steps
    return MICRO_LATTICE + f"""region box block -3.5 19.5 -0.5 3.5 -0.5 3.5
create_box 2 box
region soil block 0 15.5 0 2.5 0 2.5
region notch block 7.5 8.5 -1 3.5 1.5 3.5 side out
region notched intersect 2 soil notch
create_atoms 1 region notched
region wl block -2.2 -0.5 0 2.5 0 2.5
region wr block 15.5 17.2 0 2.5 0 2.5
create_atoms 2 region wl
create_atoms 2 region wr
{soil_and_container("wall")}fix dry soil suction/ramp 0.0 {smax} {nsteps}
fix crack all peri/unsat/fracture pair 1 1 energy {g0} pair 1 2 energy off stretch off {fracture_extra}
compute pa all peri/unsat/atom
peri/unsat/relax {relax_steps}
{extra_after}write_dump soil custom {dump} id x y z c_pa[5] modify format float %.17g
"""


def notched_bar_continuation(relax="peri/unsat/relax 16"):
    """Continue the notched bar from half.restart (written after load step 4)."""
    return f"""units micro
atom_style peri
atom_modify map array
read_restart half.restart
neighbor 300.0 bin
fix wallfix wall setforce 0.0 0.0 0.0
fix dry soil suction/ramp 0.0 100.0 20
fix crack all peri/unsat/fracture pair 1 1 energy 8.0 pair 1 2 energy off stretch off
compute pa all peri/unsat/atom
{relax}
write_dump soil custom rest.dump id x y z c_pa[5] modify format float %.17g
"""


def ranks_and_restart_agree(rundir, bar, continuation, mode_text=None):
    """The notched bar built by bar(relax_steps=..., extra_after=..., dump=...)
    on 1 and 2 ranks gives the same broken count at every load step and the
    same damage per point; stopped after load step 4 with a restart and
    continued on 2 ranks by `continuation`, it ends with the same crack set."""
    runs = {}
    for np_ in (1, 2):
        p = run_lmp(bar(dump=f"out{np_}.dump"), rundir, nprocs=np_, name=f"in.np{np_}")
        assert p.returncode == 0, p.stdout[-2000:]
        if mode_text:
            assert mode_text in p.stdout
        runs[np_] = (relax_table(p.stdout), crack_set(rundir / f"out{np_}.dump"))
    table1 = runs[1][0]
    assert table1[-1]["total"] > 0 and all(r["converged"] for r in table1)
    assert [r["total"] for r in table1] == [r["total"] for r in runs[2][0]]
    np.testing.assert_allclose(runs[1][1], runs[2][1], atol=1e-12)

    # stop half way, write a restart, continue in a new LAMMPS on 2 ranks
    p = run_lmp(bar(relax_steps=4, extra_after="write_restart half.restart\n", dump="half.dump"),
                rundir, name="in.half")
    assert p.returncode == 0, p.stdout[-2000:]
    p = run_lmp(continuation, rundir, nprocs=2, name="in.rest")
    assert p.returncode == 0, p.stdout[-2000:]
    assert "Unused restart file" not in p.stdout, p.stdout[:3000]    # every state restored
    table = relax_table(p.stdout)
    assert table[0]["step"] == 5 and table[-1]["step"] == 20
    assert table[-1]["total"] == table1[-1]["total"]
    np.testing.assert_allclose(crack_set(rundir / "rest.dump"), runs[1][1], atol=1e-12)


CRASH = ("Segmentation", "signal 11", "core dumped", "Abort", "nan", "NaN")


def assert_clean_error(p, message):
    assert p.returncode != 0, p.stdout[-2000:]
    assert "ERROR" in p.stdout and message in p.stdout, p.stdout[-2000:]
    for crash in CRASH:
        assert crash not in p.stdout, p.stdout[-2000:]


def block(extra_before="", extra_after="", nsteps=4, smax=100.0, coeff="4.9e4 1.88e4",
          style="peri", fracture="pair 1 1 stretch 1.0e-3", relax="peri/unsat/relax 4"):
    """A free 5 x 3 x 2 mm soil block (1 mm lattice, units micro)."""
    head = MICRO_LATTICE.replace("atom_style peri", f"atom_style {style}")
    peri = style == "peri"
    return head + f"""region box block -0.5 5.5 -0.5 3.5 -0.5 2.5
create_box 1 box
create_atoms 1 box
{"set group all volume 1.0e9" if peri else "mass 1 1.0"}
{"set group all density 1.8" if peri else ""}
pair_style peri/unsat
{f"pair_coeff 1 1 {coeff} 3015.0 20.0 2.0 0.0 1.0" if coeff else ""}
{extra_before}
fix dry all suction/ramp 0.0 {smax} {nsteps}
fix crack all peri/unsat/fracture {fracture}
{relax}
{extra_after}
"""


def placed_points(xs, types, ntypes, xhi):
    """Input preamble: points at (x, 0, 0) um of the given types, 1 mm^3 each
    (units micro), in a box from -2 mm to xhi."""
    atoms = "\n".join(f"create_atoms {t} single {x} 0 0 units box" for x, t in zip(xs, types))
    return f"""units micro
boundary m m m
atom_style peri
atom_modify map array
region box block -2000 {xhi} -2000 2000 -2000 2000 units box
create_box {ntypes} box
{atoms}
set group all volume 1.0e9
set group all density 1.8
"""


def restrained_block(mode, nsteps=6, frozen=False):
    """The free block pinned at its base layer by fix setforce; frozen: the
    base layer is type 2, frozen in the pair style (mode newton's rule), the
    suction on the soil (type 1) only."""
    text = block(smax=100.0, nsteps=nsteps, fracture="pair 1 1 stretch 1.0",
                 relax=f"peri/unsat/relax {nsteps} mode {mode}",
                 extra_before="region b block -1 6 -1 4 -1 0.5\ngroup base region b\n"
                 "fix pin base setforce 0.0 0.0 0.0",
                 extra_after="write_dump all custom out.dump id x y z modify format float %.17g")
    if frozen:
        for old, new in (("create_box 1 box", "create_box 2 box"),
                         ("fix pin base setforce", "set group base type 2\nfix pin base setforce"),
                         ("pair_style peri/unsat\n", "pair_style peri/unsat frozen 2\n"),
                         ("pair_coeff 1 1 4.9e4", "pair_coeff * * 4.9e4"),
                         ("fix dry all suction/ramp", "group soil type 1\nfix dry soil suction/ramp")):
            assert old in text
            text = text.replace(old, new)
    return text


def relaxed_blocks(rundir, modes, frozen=False):
    """{mode: (positions, relax table)} of the restrained block, every load
    step converged, and the largest displacement from the 1 mm lattice."""
    res = {}
    for mode in modes:
        p = run_lmp(restrained_block(mode, frozen=frozen), rundir, name="in.blk")
        assert p.returncode == 0, p.stdout[-2000:]
        rows = relax_table(p.stdout)
        assert len(rows) == 6 and all(r["converged"] for r in rows)
        d = read_dump(rundir / "out.dump")
        res[mode] = (np.c_[d["x"], d["y"], d["z"]], rows)
    xs = res[modes[0]][0]
    umax = np.abs(xs - np.round(xs / 1000.0) * 1000.0).max()
    assert umax > 0
    return res, umax


def cli(*args, timeout=300, **kw):
    return subprocess.run([sys.executable, "-m", "pydriver", *map(str, args)], cwd=kw.pop("cwd", REPO),
                          capture_output=True, text=True, timeout=timeout, **kw)


def tiny(**params):
    base = {"loading.steps": 2, "output.dump_every": 1, "output.map_steps": []}
    base.update(params)
    return load(TINY).with_params(base)


def scene_file(tmp_path, text_changes=(), name="s.toml"):
    text = TINY.read_text()
    for a, b in text_changes:
        assert a in text
        text = text.replace(a, b)
    f = tmp_path / name
    f.write_text(text)
    return f


def assert_input_error(p, *words):
    assert p.returncode == 2, (p.returncode, p.stdout[-1000:], p.stderr[-2000:])
    assert "Traceback" not in p.stderr, p.stderr
    for w in words:
        assert w in p.stderr, p.stderr


def alive(pid):
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def processes_under(path):
    """Live processes whose working directory is inside path (LAMMPS runs there)."""
    found = set()
    path = str(Path(path).resolve())
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                if os.readlink(f"/proc/{d}/cwd").startswith(path) and alive(int(d)):
                    found.add(int(d))
            except OSError:
                pass
    return found


def wait_gone(check, timeout=15):
    deadline = time.time() + timeout
    while time.time() < deadline:
        left = check()
        if not left:
            return
        time.sleep(0.2)
    raise AssertionError(f"still running: {left}")


def wait_for(cond, timeout=180):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if cond():
            return
        time.sleep(0.1)
    raise AssertionError("timed out")


def finished(out):
    """The finished runs of a sweep directory: name -> mtime of its result.json.
    A run still in its staging directory (`.<name>.staging-...`, where it
    writes result.json before it is moved into place) is not finished."""
    return {p.parent.name: p.stat().st_mtime_ns for p in out.glob("*/result.json")
            if not p.parent.name.startswith(".")}


def png_size(path):
    head = Path(path).read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR"
    return struct.unpack(">II", head[16:24])
