"""Write a scene as a LAMMPS input (units micro) with its data file.

Scenes are SI; the factors to LAMMPS' `units micro` are in pydriver.units,
the data-file writer in pydriver.lammpsio.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from . import geometry as geo
from .lammpsio import write_data  # noqa: F401  (the peri data-file writer)
from .schema import FRACTURE_PAIRS, lookup, pair_command, pair_off

from . import units
from .units import DENSITY, ENERGY_AREA, FORCE_VOL2, LENGTH, PRESSURE, STIFF_AREA  # noqa: F401

from .lammpsio import DUMP_COLUMNS  # noqa: E402


def _fmt(v):
    return f"{v:.10g}"


_WORD = re.compile(r"[A-Za-z0-9_+.-]+")
# the container types as one LAMMPS range (geometry numbers them after the soil)
CONTAINER = f"{geo.BED}*{geo.WALL}"
assert (geo.BED, geo.ANCHOR, geo.WALL) == (geo.SOIL + 1, geo.SOIL + 2, geo.SOIL + 3)


def comment(text) -> str:
    """Text made safe for a `#` comment line of a LAMMPS input or a shell script:
    one line (every control character, line and paragraph separator becomes
    '?'), no trailing '&' or backslash (LAMMPS and bash would join the next
    line onto the comment).  Scene text reaches an input only through this."""
    out = "".join(c if c.isprintable() else "?" for c in str(text)).rstrip()
    while out.endswith(("&", "\\")):
        out = out[:-1].rstrip()
    return out


def input_word(text: str, what: str) -> str:
    """A word written as a LAMMPS argument (a folder name in `read_data`): only
    letters, digits, '_', '+', '.', '-', so it cannot end the command, start
    another, be a variable or a comment; otherwise a SceneError naming it."""
    from .schema import SceneError

    if not _WORD.fullmatch(text) or text in (".", ".."):
        raise SceneError(f"{what} {text!r}: cannot be written into a LAMMPS input (allowed: "
                         "letters, digits, '_', '+', '.', '-'); give -o DIR to write the "
                         "inputs elsewhere")
    return text


def uses_contact(scene, geom) -> bool:
    """Contact is needed where the container (bed) can touch the soil or where
    fracture can open free surfaces that may close again."""
    if not scene["contact"]["enabled"]:
        return False
    return bool(np.any(geom.types == geo.BED)) or soil_cracks(scene)


def soil_cracks(scene) -> bool:
    """Some soil-soil fracture criterion is on."""
    soil = scene["fracture"]["soil"]
    return soil["energy"] > 0 or soil["critical_stretch"] > 0


def flow_lines(scene, geom) -> str:
    """fix peri/unsat/flow of a drying scene: the soil dries through its top
    layer (and its crack faces), from suction_start, in units micro."""
    fp = scene.flow_parameters()
    soil_z = geom.X[geom.soil, 2]
    ztop = (soil_z.max() - 0.5 * geom.info["layer"]) * LENGTH
    cracks = (f" cracks {_fmt(fp['crack_damage'])}"
              if fp["crack_damage"] > 0 and fp["evaporation"] > 0 else "")
    return (f"# drying: top layer (z > {ztop:.6g} um) evaporates {fp['evaporation']:.4g} m/s "
            f"potential, K_h {scene['flow']['conductivity']:.4g} m/s, {fp['step_time']:.6g} s "
            "per load step\n"
            f"region          toplayer block INF INF INF INF {_fmt(ztop)} INF units box\n"
            "group           toplayer region toplayer\n"
            "group           top intersect toplayer soil\n"
            f"fix             flow soil peri/unsat/flow porosity {_fmt(fp['porosity'])} "
            f"mobility {_fmt(fp['mobility'] * units.MOBILITY)} "
            f"storage {_fmt(fp['storage'] * units.COMPLIANCE)} "
            f"initial {_fmt(scene['loading']['suction_start'] * PRESSURE)} "
            f"evaporation {_fmt(fp['evaporation'] * units.VELOCITY)} top{cracks} "
            f"kelvin {_fmt(fp['kelvin'] * PRESSURE)} humidity {_fmt(fp['humidity'])}"
            + (" implicit yes" if scene["flow"]["implicit"] else "") + "\n")


def input_text(scene, geom, data_name: str, dump_dir: str = "dumps", alt_dir: str | None = None) -> str:
    if alt_dir:      # dumps next to the data, from either directory
        dump_dir = "${dumpdir}"
    m, fr, lo, sv, out = (scene["material"], scene["fracture"], scene["loading"],
                          scene["solver"], scene["output"])
    K, G = scene.bulk_shear()
    delta = m["horizon"] * LENGTH
    name = scene.name
    contact = uses_contact(scene, geom)
    spacing = scene.spacing() * LENGTH
    pair = "pair_style      peri/unsat"
    if m["influence"] != "inverse":
        pair += f" influence {m['influence']}"
    if contact:
        pair += f" contact {_fmt(scene['contact']['c_sh'] * FORCE_VOL2)} " \
                f"{_fmt(scene['contact']['r_sh'] * LENGTH)}"
    present = set(int(t) for t in np.unique(geom.types))
    if present - {geo.SOIL}:           # the container is held: its own bonds are never computed
        pair += f" frozen {CONTAINER}"
    scatter = any(fr[p]["scatter"] != "none" for p in FRACTURE_PAIRS)
    frac = "fix             crack all peri/unsat/fracture sequential {}{}{} {} pair {c} {c} {}".format(
        _fmt(fr["sequential"]), (" select local" if fr["select"] == "local" else "")
        + (f" loose {_fmt(fr['loose'])}" if fr["loose"] > 0 else ""),
        f" seed {scene['scene']['seed']}" if scatter else "",
        " ".join(pair_command(p, fr[p]) for p in FRACTURE_PAIRS), pair_off(), c=CONTAINER)
    counter = "f_flow[5]" if scene["flow"]["enabled"] else "f_dry[1]"    # the load step k
    dump = (f"write_dump soil custom {dump_dir}/{name}.$({counter}:%04.0f).dump {DUMP_COLUMNS} "
            "modify format float %.10g")
    sK, sG = _fmt(K * PRESSURE), _fmt(G * PRESSURE)
    shrink = (f" shrink bbm {_fmt(m['kappa_s'])} {_fmt(m['e0'])} {_fmt(m['p_at'] * PRESSURE)}"
              if m["shrinkage"] == "bbm" else "")
    shrink += (f" stiff oh {_fmt(m['stiff_alpha'])} {_fmt(m['stiff_beta'])} "
               f"{_fmt(m['stiff_pref'] * PRESSURE)}" if m["stiffening"] == "oh" else "")
    ah = scene["container"]["adhesion_horizon"]
    adh_delta = ah * LENGTH if ah > 0 else delta
    # the optional relax keywords: those whose plugin default is the schema's
    # are written only when set
    relax_opts = ""
    if sv["maxiter"] != lookup("solver.maxiter").default:
        relax_opts += f" maxiter {sv['maxiter']}"
    if not sv["warm"]:
        relax_opts += " warm no"
    if sv["ftol_pass"] > 0 and sv["ftol_pass"] != sv["ftol"]:
        relax_opts += f" ftol/pass {_fmt(sv['ftol_pass'])}"
    if sv["adapt"] > 0:
        relax_opts += f" adapt {_fmt(sv['adapt'])}"
    if sv["dstress"] > 0:
        relax_opts += f" dstress {_fmt(sv['dstress'] * PRESSURE)}"
    # the modes' own keywords (a field that does not apply to the scene's
    # mode holds its default)
    for key in ("check", "mass", "safety", "damp", "eta", "refactor"):
        field = lookup(f"solver.{key}")
        if sv[key] != field.default:
            relax_opts += " " + field.words(sv[key], sv)
    flow_dt = (f" flow {_fmt(scene.flow_parameters()['step_time'] * units.TIME)}"
               if scene["flow"]["enabled"] else "")
    read_data = f"read_data       {input_word(data_name, 'data file')}"
    if alt_dir:
        input_word(alt_dir, "the scene's folder")      # runs from its own directory or from the one above (lmp -in inputs/x.in)
        read_data = (f'if "$(is_file({data_name}))" then "read_data {data_name}" '
                     f'"variable dumpdir string dumps" else "read_data {alt_dir}/{data_name}" '
                     f'"variable dumpdir string {alt_dir}/dumps"')
    text = f"""# {name}: generated by pydriver from {comment(Path(scene.source).name)}; do not edit.
# Regenerate: python -m pydriver write <scene.toml>.   Run: lmp -in {name}.in
# {comment(scene['scene']['description'])}
# Units micro: um, kPa, nN, energy 1e-15 J (so 1 J/m^2 = 1000, 1 N/m^6 = 1e-27).
# Types: 1 soil, 2 bed (contact only), 3 anchors / base plate (adhesion), 4 walls (adhesion).
# Points: {', '.join(f'{k} {v}' for k, v in geom.counts().items())}; seed {scene['scene']['seed']}

units           micro
dimension       3
boundary        m m m
atom_style      peri
atom_modify     map array
{read_data}
group           soil type {geo.SOIL}
group           container type {geo.BED} {geo.ANCHOR} {geo.WALL}

# soil: E = {m['youngs_modulus']:.4g} Pa, nu = {m['poisson_ratio']} -> K, G (kPa); horizon (um);
# van Genuchten sa (kPa), n, S1, S2.  Container points carry the soil moduli and are held fixed.
{pair}
pair_coeff      {geo.SOIL} {geo.SOIL} {sK} {sG} {_fmt(delta)} {_fmt(m['vg_sa'] * PRESSURE)} {_fmt(m['vg_n'])} {_fmt(m['vg_s1'])} {_fmt(m['vg_s2'])}{shrink}
pair_coeff      {CONTAINER} {CONTAINER} {sK} {sG} {_fmt(delta)}
pair_coeff      {geo.SOIL} {geo.BED} 0.0
pair_coeff      {geo.SOIL} {geo.ANCHOR} {_fmt(adh_delta)}
pair_coeff      {geo.SOIL} {geo.WALL} {_fmt(delta)}
pair_coeff      {geo.BED} {geo.ANCHOR} 0.0
pair_coeff      {geo.BED} {geo.WALL} 0.0
pair_coeff      {geo.ANCHOR} {geo.WALL} 0.0
neighbor        {_fmt(0.1 * delta)} bin
"""
    if present - {geo.SOIL}:
        text += "fix             hold container setforce 0.0 0.0 0.0\n"
    flow = scene["flow"]["enabled"]
    if flow:
        text += flow_lines(scene, geom)
    else:
        text += f"""fix             dry soil suction/ramp {_fmt(lo['suction_start'] * PRESSURE)} {_fmt(lo['suction_end'] * PRESSURE)} {lo['steps']}
"""
    if scene["container"]["base"] == "frictional":
        bf = scene.base_friction()
        text += (f"# frictional base: shear stiffness {bf['stiffness']:.4g} Pa/m, strength "
                 f"{bf['cohesion']:.4g} + {bf['friction']:.4g} x {bf['normal']:.4g} Pa "
                 "(self-weight), on the soil's bottom layer\n"
                 f"fix             base soil peri/unsat/friction base 0 layer "
                 f"{_fmt(geom.info['layer'] * LENGTH)} stiffness "
                 f"{_fmt(bf['stiffness'] * STIFF_AREA)} cohesion {_fmt(bf['cohesion'] * PRESSURE)}"
                 f" friction {_fmt(bf['friction'])} normal {_fmt(bf['normal'] * PRESSURE)}"
                 + (f" normal_stiffness {_fmt(bf['normal_stiffness'] * STIFF_AREA)}"
                    if bf["normal_stiffness"] > 0 else "") + "\n")
    # the fracture fix after every fix that adds forces: it holds the points
    # left without bonds by zeroing their force last
    if soil_cracks(scene):
        text += frac + "\n"
    # bonds: the soil-soil reference list once, the broken ones with every dump
    bonds = (f"write_dump soil local {dump_dir}/{name}.bonds.dump index c_bonds[1] c_bonds[2] "
             "c_bonds[6] modify format float %.10g")
    broken = (f"write_dump soil local {dump_dir}/{name}.broken.$({counter}:%04.0f).dump index "
              "c_broken[1] c_broken[2] c_broken[4] c_broken[5] c_broken[7] modify format float "
              "%.10g")
    text += f"""compute         pa all peri/unsat/atom
compute         bonds soil peri/unsat/bond/local
compute         broken soil peri/unsat/bond/local broken
min_style       {sv['min_style']}

shell           mkdir {dump_dir}
thermo_style    custom step {"f_flow[5] f_flow[1]" if flow else "f_dry[1] f_dry[4]"} pe
run             0 post no                          # families, load step 0, reference dumps
{dump.replace(f'$({counter}:%04.0f)', '0000')}
{bonds}
peri/unsat/relax {lo['steps']} mode {sv['mode']} ftol {_fmt(sv['ftol'])} passes {sv['passes']} dmax {_fmt(sv['dmax_fraction'] * spacing)}{relax_opts}{flow_dt} every {out['dump_every']} "{dump}" "{broken}"
"""
    if lo["steps"] % out["dump_every"]:
        for d in (dump, broken):
            text += d.replace(f"$({counter}:%04.0f)", f"{lo['steps']:04d}") + "\n"
    return text


def _ours(path: Path) -> bool:
    """A file this writer made (so it may be overwritten), judged by its first bytes."""
    try:
        head = path.read_bytes()[:200].decode("utf-8", "replace")
    except OSError:
        return False
    if path.suffix == ".in":
        return "generated by pydriver" in head.splitlines()[0] if head else False
    if path.suffix == ".data":
        return head.startswith("peri-unsat scene")
    if path.suffix == ".json":
        try:
            rec = json.loads(path.read_text())
        except (OSError, ValueError):
            return False
        return isinstance(rec, dict) and "scene" in rec and "counts" in rec
    return False


def write(scene, outdir: Path, name: str | None = None, alt_dir: str | None = None):
    """Geometry, data file, input and a JSON record of the resolved scene.
    Overwrites only files this writer made; any other file of the same name
    is an error (RunDirError)."""
    from .rundir import RunDirError

    outdir = Path(outdir)
    name = name or scene.name
    for ext in (".data", ".in", ".json"):
        f = outdir / f"{name}{ext}"
        if f.exists() and (not f.is_file() or not _ours(f)):
            raise RunDirError(f"{f}: exists and was not written by the driver; it is left "
                              "untouched. Choose another output directory or scene name")
    outdir.mkdir(parents=True, exist_ok=True)
    geom = geo.build(scene)
    if not uses_contact(scene, geom):          # a contact-only bed does nothing
        keep = geom.types != geo.BED
        geom = geo.Geometry(geom.X[keep], geom.V[keep], geom.types[keep], geom.box, geom.info)
    text = input_text(scene, geom, f"{name}.data", alt_dir=alt_dir)    # refuses before writing
    write_data(outdir / f"{name}.data", geom, scene)
    (outdir / f"{name}.in").write_text(text)
    record = {"scene": scene.data, "source": Path(scene.source).name, "counts": geom.counts(),
              "geometry": {k: v for k, v in geom.info.items()},
              "soil_volume_points": float(geom.V[geom.soil].sum())}
    (outdir / f"{name}.json").write_text(json.dumps(record, indent=1, default=float))
    return geom
