"""Every scene parameter, declared once: kind, unit, default, rule, meaning.

Validation (scene.py), the field table of doc/scenes.md (`table()`, kept in
step by a test), the input writer (inputs.py: the LAMMPS keyword of each
fracture parameter) and the `-p FIELD=...` parsing of sweeps (`parse()`) all
read these declarations.  A rule is written once, as text in a small
grammar that is also what runs:

    "> 0", ">= 0", "< X", "<= material.horizon"   comparisons
    "in (0, 1]", "in [vg_s1, 1]"                   intervals, open ( ) or closed [ ]
    "in 1..1000000"                                integer ranges
    ">= ftol, or 0"                                ", or 0": zero is allowed too

An operand is a number or another field (`name` in the same section or
`section.name`); the message names the field, quotes the rule, gives the
values of the fields it refers to and the value found.  Rules no grammar
can say (a name's characters, a horizon above the point spacing) are a
`check` function next to their text.  `applies` limits a field to scenes
where another field has given values: set elsewhere, it is an error.

Fracture parameters are per type pair: `[fracture.soil]`, `[fracture.adhesion]`
and `[fracture.wall]` share the fields of `PAIR_FIELDS`; adding one there adds
it to every pair, its keyword to `fix peri/unsat/fracture ... pair I J`, its
line to the doc table and its check.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Callable

from . import units
from .geometry import ANCHOR, SOIL, WALL

KINDS = ("bar", "disc")
MAX_STEPS = 1_000_000
MAX_DESCRIPTION = 200
INT_MAX = 2**31 - 1          # LAMMPS reads integers as 32-bit (utils::inumeric)
REQUIRED = object()
NOTSET = object()
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_+.-]{0,63}")
# names the driver gives its own files in a run directory
RESERVED_NAMES = {"result", "results", "steps", "metrics", "log", "sweep", "maps", "dumps"}


class SceneError(ValueError):
    """A scene field breaks a rule; the message names the field and the rule."""


@dataclass(frozen=True)
class Field:
    """One scene parameter.

    kind: float (SI number; `dim` names its dimension for unit strings), int,
    str, bool, choice (one of `choices`), list3int, intlist.
    rule: grammar text (module docstring), or words checked by `check(value,
    scene) -> bool`.  applies: (path, values): only where that field is one
    of the values.  kinds: the scene kinds it belongs to.  disc: the disc's
    default where it differs.  keyword: its keyword in the LAMMPS command.
    """

    kind: str
    default: Any
    doc: str = ""
    dim: str | None = None
    choices: tuple = ()
    rule: str = ""
    check: Callable | None = None
    applies: tuple | None = None
    kinds: tuple = KINDS
    disc: Any = NOTSET
    keyword: str | None = None
    emit: Callable | None = None      # words of the LAMMPS command: emit(value, table) in SI

    def words(self, value, table) -> str:
        """This field's words in its LAMMPS command (units micro): `keyword value`,
        0 written as `off`, or what `emit` makes of it."""
        if self.emit is not None:
            return self.emit(value, table)
        if self.kind == "float":
            return f"{self.keyword} {units.to_micro(value, self.dim):.10g}" if value > 0 \
                else f"{self.keyword} off"
        return f"{self.keyword} {value}"

    def default_for(self, kind):
        return self.disc if kind == "disc" and self.disc is not NOTSET else self.default


def _one_of(values):
    """'a', 'a or b', 'a, b or c'."""
    words = [str(v) for v in values]
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " or " + words[-1]


def real(default, doc="", dim=None, rule="", **kw):
    return Field("float", default, doc, dim=dim, rule=rule, **kw)


def integer(default, doc="", rule="", **kw):
    return Field("int", default, doc, rule=rule, **kw)


def choice(choices, default, doc="", **kw):
    return Field("choice", default, doc, choices=tuple(choices), **kw)


def flag(default, doc="", **kw):
    return Field("bool", default, doc, **kw)


def _name_ok(v, scene, table):
    return bool(_NAME.fullmatch(v)) and ".." not in v and v.lower() not in RESERVED_NAMES


def _description_ok(v, scene, table):
    return len(v) <= MAX_DESCRIPTION and v.isprintable()


def _horizon_ok(v, scene, table):
    return v > scene.spacing(), {"the largest point spacing": scene.spacing()}


def _map_steps_ok(v, scene, table):
    n = scene["loading"]["steps"]
    return all(1 <= k <= n for k in v), {"steps": n}


def _scatter_ok(v, scene, table):
    kind = table["scatter"]
    return (kind == "none" or (kind == "weibull" and v >= 1)
            or (kind == "normal" and 0 < v <= 0.3)), {"scatter": kind}


def _strength_words(law, table):
    if law == "stretch":
        return ""
    return f"strength bishop {units.to_micro(table['strength_t0'], 'pressure'):.10g}"


def _strength_ok(v, scene, table):
    return table["strength"] == "stretch" or v > 0, {"strength": table["strength"]}


def _scatter_words(kind, table):
    if kind == "none":
        return ""
    per = " per point" if table.get("scatter_per", "bond") == "point" else ""
    return f"scatter {kind} {table['scatter_value']:.10g}{per}"


BAR, DISC = ("bar",), ("disc",)
FRICTIONAL = ("container.base", ("frictional",))
FLOW = ("flow.enabled", (True,))
DYNAMIC = ("solver.mode", ("dynamic",))
NEWTON = ("solver.mode", ("newton",))
BBM = ("material.shrinkage", ("bbm",))
OH = ("material.stiffening", ("oh",))
QUASI_STATIC = ("solver.mode", ("staggered", "single", "newton"))

# the fields of each per-pair fracture table, and the tables with their
# LAMMPS type pairs and defaults
PAIR_FIELDS = {
    "energy": lambda d, who: real(d["energy"], f"critical energy release rate G0 of {who} bonds "
                               "(0 = off)", "energy/area", ">= 0", keyword="energy"),
    "critical_stretch": lambda d, who: real(d["critical_stretch"], f"critical stretch of {who} "
                                         "bonds (0 = off)", None, ">= 0", keyword="stretch"),
    "shear": lambda d, who: real(d.get("shear", 0.0), f"critical tangential strain gamma_c of "
                              f"{who} bonds: the relative displacement of the ends across the "
                              "bond, rotation and free shrinkage removed, over r0; with the "
                              "stretch under an elliptic envelope (0 = off)", None, ">= 0",
                              keyword="shear",
                              emit=lambda v, t: f"shear {v:.10g}" if v > 0 else ""),
    "scatter": lambda d, who: choice(("none", "weibull", "normal"), "none",
                                f"per-bond strength factor of {who} bonds on both criteria, "
                                "a pure function of scene.seed and the two atom tags",
                                keyword="scatter", emit=_scatter_words),
    "scatter_value": lambda d, who: real(0.0, "the scatter's Weibull modulus or coefficient of "
                                      "variation", None, "a Weibull modulus >= 1, or a normal "
                                      "CoV in (0, 0.3]", check=_scatter_ok,
                                      emit=lambda v, t: ""),
    "scatter_per": lambda d, who: choice(("bond", "point"), "bond",
                                    "bond: one factor per bond; point: one per point, a bond "
                                    "taking the smaller of its two points' (weak points act "
                                    "as flaws)", emit=lambda v, t: ""),
    "strength": lambda d, who: choice(("stretch", "bishop"), "stretch",
                                 f"strength law of {who} bonds: stretch, the criteria as given "
                                 "at every suction; bishop, a tensile strength strength_t0 + "
                                 "S_r s (Bishop's effective stress) over the stiffness factor: "
                                 "critical stretch and tangential strain times "
                                 "sigma_t(s)/sigma_t0 / f(s), energy times its square / f(s)",
                                 keyword="strength", emit=_strength_words),
    "strength_t0": lambda d, who: real(0.0, "tensile strength at saturation of the bishop "
                                    "strength law", "pressure", "> 0 with strength = bishop",
                                    check=_strength_ok, emit=lambda v, t: ""),
}
FRACTURE_PAIRS = {
    "soil": ((SOIL, SOIL), "soil-soil", {"energy": 0.98, "critical_stretch": 3.8e-4}),
    "adhesion": ((SOIL, ANCHOR), "soil-anchor and soil-base",
                 {"energy": 0.0, "critical_stretch": 0.0}),
    "wall": ((SOIL, WALL), "soil-wall", {"energy": 0.0, "critical_stretch": 1.9e-4}),
}


def pair_command(name: str, table: dict) -> str:
    """`pair I J ...` of fix peri/unsat/fracture for one per-pair table (SI values)."""
    (i, j), _who, _defaults = FRACTURE_PAIRS[name]
    spec = _pair_table(name)
    words = [f"pair {i} {j}"] + [spec[k].words(table[k], table) for k in spec]
    return " ".join(w for w in words if w)


def pair_off() -> str:
    """The keywords that make a pair unbreakable: `energy off stretch off`."""
    d = FRACTURE_PAIRS["adhesion"][2]
    return " ".join(f.words(0.0, {}) for f in (m(d, "") for m in PAIR_FIELDS.values())
                    if f.kind == "float" and f.emit is None)


def _pair_table(name):
    _types, who, defaults = FRACTURE_PAIRS[name]
    return {k: make(defaults, who) for k, make in PAIR_FIELDS.items()}


SCHEMA: dict[str, dict] = {
    "scene": {
        "name": Field("str", REQUIRED, "names the run's files",
                      rule="1-64 letters, digits, '_', '-', '+' or '.', starting with a letter "
                           "or digit, no '..', not a name the driver uses for its own files "
                           f"({', '.join(sorted(RESERVED_NAMES))})", check=_name_ok),
        "kind": choice(KINDS, REQUIRED, "the experiment: bar (section 3.1) or disc (section 3.2)"),
        "seed": integer(1, "seeds the disc's points and the strength scatter; recorded with every "
                  "result", f"in 0..{2**31 - 1}"),
        "description": Field("str", "", "one line, written into the input as a comment",
                             rule=f"one line of at most {MAX_DESCRIPTION} printable characters",
                             check=_description_ok),
    },
    "geometry": {
        "length": real(0.295, "bar length", "length", "> 0", kinds=BAR),
        "width": real(0.012, "bar width", "length", "> 0", kinds=BAR),
        "thickness": real(0.003, "soil thickness", "length", "> 0", disc=0.004),
        "grid": Field("list3int", [196, 7, 2], "bar points along x, y, z (equal cells)",
                      rule="three positive integers nx ny nz", kinds=BAR),
        "diameter": real(0.118, "disc diameter", "length", "> 0", kinds=DISC),
        "points": integer(23000, "disc points (Poisson-disc sampled)", ">= 100", kinds=DISC),
        "radius_min": real(0.0005, "smallest point radius", "length", "> 0", kinds=DISC),
        "radius_max": real(0.001, "largest point radius", "length", ">= radius_min", kinds=DISC),
    },
    "material": {
        "youngs_modulus": real(50e6, "Young's modulus E", "pressure", "> 0", disc=30e6),
        "poisson_ratio": real(0.33, "Poisson's ratio", None, "in (-1, 0.5)", disc=0.3),
        "horizon": real(0.003, "peridynamic horizon delta", "length",
                     "> the largest point spacing", check=_horizon_ok),
        "density": real(1800.0, "mass density (self-weight, physical masses)", "density", "> 0"),
        "vg_sa": real(20e3, "van Genuchten air-entry suction", "pressure", "> 0"),
        "vg_n": real(2.0, "van Genuchten n", None, "> 1"),
        "vg_s1": real(0.0, "residual degree of saturation", None, "in [0, 1]"),
        "vg_s2": real(1.0, "saturated degree of saturation", None, "in [vg_s1, 1]"),
        "influence": choice(("inverse", "unit", "gaussian"), "inverse", "influence function"),
        "shrinkage": choice(("paper", "bbm"), "paper", "shrinkage law: the paper's suction "
                       "stress S_r s, or the Barcelona Basic Model's elastic suction strain "
                       "-kappa_s/(1+e0) ln((s+p_at)/p_at) (doc/pair_peri_unsat.md)"),
        "kappa_s": real(0.04, "swelling index for suction of the BBM law", None, "> 0",
                     applies=BBM),
        "e0": real(0.8, "void ratio of the BBM law", None, "> 0", applies=BBM),
        "p_at": real(100e3, "reference (atmospheric) pressure of the BBM law", "pressure",
                  "> 0", applies=BBM),
        "stiffening": choice(("constant", "oh"), "constant", "stiffness law: constant, or K and "
                         "G times 1 + alpha (s / p_ref) S_e^beta (Oh, Vanapalli and Puppala "
                         "2009; S_e the van Genuchten effective saturation)"),
        "stiff_alpha": real(0.0, "alpha of the oh stiffness law (fitted to modulus data)", None,
                         ">= 0", applies=OH),
        "stiff_beta": real(2.0, "beta of the oh stiffness law (1 for sands, 2 for fine-grained "
                        "soils)", None, ">= 0", applies=OH),
        "stiff_pref": real(1e3, "reference pressure of the oh stiffness law (Oh et al.: 1 kPa)",
                        "pressure", "> 0", applies=OH),
    },
    "fracture": {
        "soil": _pair_table("soil"),
        "adhesion": _pair_table("adhesion"),
        "wall": _pair_table("wall"),
        "sequential": real(0.01, "share of the critical bonds broken per pass", None, "in (0, 1]"),
        "select": choice(("global", "local"), "global", "which bonds a pass breaks: the worst "
                    "everywhere, or the worst of each neighbourhood"),
        "loose": real(0.0, "loose points: a point whose intact bonds span fewer dimensions than "
                      "its reference family (an eigenvalue of its bond shape tensor below this "
                      "share of the largest) loses its remaining breakable bonds (0 = off)",
                      None, "in [0, 1)"),
    },
    "container": {
        "bed": flag(True, "a base under the soil"),
        "notches": integer(5, "notches in the bar's bed, at x = L (i + 1/2) / notches", ">= 0",
                     kinds=BAR),
        "notch_width": real(0.003, "notch width", "length", "> 0", kinds=BAR),
        "notch_style": choice(("strip", "ridge"), "strip",
                         "strip: bed points bonded to the soil's base; ridge: rigid ridges "
                         "across the width, into the soil", kinds=BAR),
        "notch_height": real(1.0, "the ridges' height as a fraction of the soil thickness", None,
                          "in (0, 1]", kinds=BAR),
        "walls": flag(True, "end walls (bar) or the ring (disc)"),
        "spacing": real(0.0, "container point spacing (0 = the soil spacing)", "length", ">= 0"),
        "adhesion_horizon": real(0.0, "reach of the soil-base adhesion bonds (0 = the soil's "
                              "horizon)", "length", "in [0, material.horizon]"),
        "base": choice(("bonded", "frictional"), "bonded",
                  "bonded: the disc's base plate bonded to the soil (adhesion bonds; the bar's "
                  "bed as its notches say); frictional: the base plate in contact only and the "
                  "soil's bottom layer sliding on the base (fix peri/unsat/friction)"),
        "base_stiffness": real(0.0, "shear stiffness of a frictional base (0 = G / the soil's "
                            "spacing)", "pressure/length", ">= 0", applies=FRICTIONAL),
        "base_cohesion": real(0.0, "shear strength of a frictional base (interface cohesion)",
                           "pressure", ">= 0", applies=FRICTIONAL),
        "base_friction": real(0.0, "friction coefficient of a frictional base, on the self-weight "
                           "rho g thickness", None, ">= 0", applies=FRICTIONAL),
        "base_normal_stiffness": real(0.0, "normal stiffness of an adhesive frictional base "
                                   "(0 = contact only; without it the layer curls off the base)",
                                   "pressure/length", ">= 0", applies=FRICTIONAL),
    },
    "contact": {
        "enabled": flag(True, "short-range contact forces (soil-container, closing cracks)"),
        "c_sh": real(2.5e19, "contact stiffness", "force/volume^2", "> 0"),
        "r_sh": real(0.00075, "contact distance", "length", "in (0, material.horizon]"),
    },
    "loading": {
        "suction_start": real(0.0, "suction at load step 0", "pressure", ">= 0"),
        "suction_end": real(250e3, "suction at the last load step", "pressure", ">= suction_start",
                         disc=4e6),
        "steps": integer(250, "load steps", f"in 1..{MAX_STEPS}", disc=200),
        "duration": real(0.0, "drying time of a flow scene (each load step is duration / steps; "
                      "the suction then comes from the flow, starting at suction_start, and "
                      "suction_end only bounds the small-strain check)", "time", ">= 0"),
    },
    "flow": {
        "enabled": flag(False, "drying from the top surface by unsaturated flow (fix "
                     "peri/unsat/flow) instead of a uniform suction ramp"),
        "porosity": real(0.4, "porosity", None, "in (0, 1)", applies=FLOW),
        "conductivity": real(1e-9, "saturated hydraulic conductivity K_h", "velocity", "> 0",
                          applies=FLOW),
        "storage": real(0.0, "specific storage (0 = 1/K, the drained compressibility of the "
                     "skeleton)", "compliance", ">= 0", applies=FLOW),
        "evaporation": real(3e-3 / 86400, "potential evaporation rate from the top surface "
                         "(3 mm/day)", "velocity", ">= 0", applies=FLOW),
        "humidity": real(0.5, "relative humidity of the air (Kelvin's law at the surface)", None,
                      "in [0, 1)", applies=FLOW),
        "temperature": real(293.15, "temperature of Kelvin's law", "temperature", "> 0",
                         applies=FLOW),
        "crack_damage": real(0.5, "points whose damage reaches this evaporate through their "
                          "crack faces too (0 = off)", None, "in [0, 1]", applies=FLOW),
        "implicit": flag(False, "backward Euler for the flow (one step per load step, for starts "
                      "from saturation) instead of explicit sub-steps", applies=FLOW),
    },
    "solver": {
        "preset": choice(("none", "fast", "balanced", "accurate"), "none",
                    "fills the solver fields the scene does not set (PRESETS; measured cost "
                    "and error in doc/peri_unsat_relax.md)"),
        "mode": choice(("staggered", "single", "dynamic", "newton"), "staggered",
                  "staggered/single: quasi-static minimisation; dynamic: damped explicit "
                  "dynamics; newton: quasi-static (as staggered) by preconditioned "
                  "Newton-Krylov"),
        "check": integer(10, "dynamics steps between bond checks", ">= 1", applies=DYNAMIC,
                   keyword="check"),
        "mass": choice(("adr", "block", "physical"), "adr", "fictitious masses (adaptive "
                  "dynamic relaxation): scalar or 3x3 blocks of the stiffness bound; or rho V",
                  applies=DYNAMIC, keyword="mass"),
        "safety": real(0.9, "time step of the dynamics as a fraction of the largest step its "
                    "stiffness bound makes stable", None, "in (0, 1]", applies=DYNAMIC,
                    keyword="safety"),
        "damp": real(1.0, "damping of the dynamics as a share of the critical damping of the "
                  "motion's current frequency (2 omega)", None, "in (0, 1]", applies=DYNAMIC,
                  keyword="damp"),
        "eta": real(0.1, "relative tolerance of a Newton iteration's linear solve", None,
                 "in (0, 1)", applies=NEWTON, keyword="eta"),
        "refactor": integer(20, "CG iterations of a Newton iteration that call for a new "
                         "preconditioner after bonds broke (0 = after every break)", ">= 0",
                         applies=NEWTON, keyword="refactor"),
        "ftol": real(1e-6, "force tolerance of a relaxation (relative)", None, "> 0"),
        "dmax_fraction": real(0.01, "largest line-search move, as a fraction of the spacing",
                           None, "in (0, 0.5]"),
        "passes": integer(1000, "break-relax passes per load step at most", ">= 1"),
        "maxiter": integer(20000, "minimizer iterations per relaxation", ">= 1", keyword="maxiter"),
        "warm": flag(True, "start each load step from the extrapolated displacement"),
        "ftol_pass": real(0.0, "tolerance between break passes (0 = ftol)", None, ">= ftol, or 0",
                       applies=QUASI_STATIC),
        "adapt": real(0.0, "sub-step while a bond would pass 1 + adapt (0 = off)", None, ">= 0",
                   applies=QUASI_STATIC),
        "dstress": real(0.0, "equal sub-steps raising the suction stress S_r s by at most this "
                     "(0 = off; not with adapt)", "pressure", ">= 0"),
        "min_style": choice(("cg", "sd", "fire"), "cg", "LAMMPS minimizer"),
        "nprocs": integer(1, "MPI ranks", ">= 1"),
    },
    "output": {
        "dump_every": integer(10, "load steps between dumps", ">= 1"),
        "map_steps": Field("intlist", [], "load steps drawn as maps ([] = the last six dumps)",
                           rule="load steps in 1..steps", check=_map_steps_ok),
        "amplification": real(15.0, "deformation amplification of the maps", None, "> 0",
                           disc=5.0),
        "crack_damage": real(0.25, "a point is cracked when its damage reaches this (crack "
                          "classification, crack images)", None, "in (0, 1]"),
        "open_strain": real(5e-3, "consistency check only (metrics.csv fragments_open_strain): "
                         "pieces when an intact bond whose ends have moved apart by more than "
                         "this times its length (free shrinkage removed) no longer holds; "
                         "fragments and through cracks come from intact bonds alone", None,
                         "> 0", disc=1e-2),
        "pixel": real(0.25e-3, "edge of the pixels of the disc's top-view crack image", "length",
                   "> 0", kinds=DISC),
        "point_radius": real(0.8e-3, "a pixel of the disc's crack image takes the largest damage "
                          "of the points this close", "length", "> pixel", kinds=DISC),
        "junction_ring": integer(8, "radius (pixels) of the ring around a junction of the disc's "
                           "crack skeleton in which its branches are counted", ">= 2",
                           kinds=DISC),
        "min_cell_area": real(4e-6, "smallest intact region of the disc's crack image counted as "
                           "a cell", "area", "> 0", kinds=DISC),
    },
}

# names of earlier versions: a scene using one is told the new name
RENAMED = {
    "fracture.energy": "fracture.soil.energy",
    "fracture.critical_stretch": "fracture.soil.critical_stretch",
    "fracture.adhesion_energy": "fracture.adhesion.energy",
    "fracture.adhesion_stretch": "fracture.adhesion.critical_stretch",
    "fracture.wall_energy": "fracture.wall.energy",
    "fracture.wall_stretch": "fracture.wall.critical_stretch",
    "fracture.scatter": "fracture.soil.scatter",
    "fracture.scatter_value": "fracture.soil.scatter_value",
}


@dataclass(frozen=True)
class SceneRule:
    """A rule over several fields, reported under `path`: `holds(scene)` gives
    True/False or (True/False, {name: value shown})."""

    path: str
    rule: str
    holds: Callable


def _dstress_adapt(sc):
    sv = sc["solver"]
    return not (sv["dstress"] > 0 and sv["adapt"] > 0), {"dstress": sv["dstress"],
                                                        "adapt": sv["adapt"]}


def _dumped_maps(sc):
    out, last = sc["output"], sc["loading"]["steps"]
    bad = [k for k in out["map_steps"] if k % out["dump_every"] and k != last]
    return not bad, {"dump_every": out["dump_every"], "not dumped": bad}


def _small_strain(sc):
    strain, at = sc.max_shrinkage_strain()
    return strain <= MAX_SHRINKAGE_STRAIN, {"strain": strain, "at suction (Pa)": at,
                                            "youngs_modulus (Pa)": sc["material"]["youngs_modulus"]}


def _fits_memory(sc):
    need, avail = sc.bond_memory(), units.available_memory()
    return need <= 0.8 * avail, {"points": sc.n_soil(),
                                 "bonds per point": round(sc.estimated_bonds_per_point()),
                                 "GiB needed": need / 2**30, "GiB available": avail / 2**30}


MAX_SHRINKAGE_STRAIN = 0.05     # the model is small-strain
SCENE_RULES = [
    SceneRule("solver.dstress", "dstress and adapt both sub-step the load; set one of them to 0",
              _dstress_adapt),
    SceneRule("loading.duration", "a flow scene (flow.enabled = true) needs a drying time > 0",
              lambda sc: not sc["flow"]["enabled"] or sc["loading"]["duration"] > 0),
    SceneRule("solver.dstress", "dstress and adapt sub-step a suction ramp; a flow scene's load "
              "step is its time step: set both to 0",
              lambda sc: not sc["flow"]["enabled"]
              or (sc["solver"]["dstress"] == 0 and sc["solver"]["adapt"] == 0)),
    SceneRule("container.base", "a frictional base needs the base (container.bed = true)",
              lambda sc: sc["container"]["base"] != "frictional" or sc["container"]["bed"]),
    SceneRule("output.map_steps", "must be dumped steps (multiples of dump_every, or the last "
              "step)", _dumped_maps),
    SceneRule("material.youngs_modulus", "the free linear shrinkage strain (S_r s / (3K), or "
              f"the BBM law's -eps_v / 3) over the ramp must stay <= {MAX_SHRINKAGE_STRAIN} "
              "(the model is small-strain): raise the modulus, lower loading.suction_end or "
              "material.kappa_s", _small_strain),
    SceneRule("geometry", "the bond storage (about three times the soil's bonds) must fit in "
              "80 % of the available memory", _fits_memory),
]


def check_scene_rules(scene):
    for r in SCENE_RULES:
        res = r.holds(scene)
        ok, refs = res if isinstance(res, tuple) else (res, {})
        if not ok:
            shown = f" ({_refs(refs)})" if refs else ""
            raise SceneError(f"{r.path}: {r.rule}{shown}")


def _refs(refs):
    return ", ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}"
                     for k, v in refs.items())


# the fields of one kind: {section: {name, ...}} (sub-tables count as one name)
KIND_FIELDS = {k: {s: {n for n, f in fs.items() if not isinstance(f, Field) or k in f.kinds}
                   for s, fs in SCHEMA.items()} for k in KINDS}


def fields(kind=None):
    """(path, Field) for every parameter (of a kind), in declaration order."""
    def walk(prefix, table):
        for name, f in table.items():
            if isinstance(f, Field):
                if kind is None or kind in f.kinds:
                    yield f"{prefix}.{name}", f
            else:
                yield from walk(f"{prefix}.{name}", f)
    for s, table in SCHEMA.items():
        yield from walk(s, table)


def lookup(path: str) -> Field:
    """The Field of a dotted path; a SceneError naming the known ones if none."""
    node: Any = SCHEMA
    parts = path.split(".")
    for i, p in enumerate(parts):
        if not isinstance(node, dict) or p not in node:
            where = ".".join(parts[:i]) or "the scene"
            known = ", ".join(node) if isinstance(node, dict) else ""
            if i == 0:
                raise SceneError(f"[{p}]: unknown section (known: {known})")
            raise SceneError(f"{path}: unknown field (known in {where}: {known})")
        node = node[p]
    if not isinstance(node, Field):
        raise SceneError(f"{path}: is a table of fields ({', '.join(node)}); name one")
    return node


# --- types ------------------------------------------------------------------------

def quantity(path: str, value: Any, dim: str | None) -> float:
    """A number, or a string with a unit of the field's dimension, in SI."""
    if isinstance(value, bool):
        raise SceneError(f"{path}: expected a number, got {value!r}")
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        m = re.fullmatch(r"\s*([-+0-9.eE]+)\s*([A-Za-z/^*.0-9]+)?\s*", value)
        if not m:
            raise SceneError(f"{path}: cannot read {value!r} as a number with a unit")
        try:
            num = float(m.group(1))
        except ValueError:
            raise SceneError(f"{path}: cannot read {value!r} as a number with a unit") from None
        unit = m.group(2)
        if unit is None:
            si = _UNIT_OF.get(dim, "")
            raise SceneError(f"{path}: {value!r} is a quoted number without a unit; write the "
                             f"number unquoted (SI{', ' + si if si else ''}) or give its unit "
                             + ("('3 mm')" if dim else "(none: it is dimensionless)"))
        if unit not in units.SYMBOLS:
            raise SceneError(f"{path}: unknown unit {unit!r} (known: {', '.join(units.SYMBOLS)})")
        udim, factor = units.SYMBOLS[unit]
        if dim is None:
            raise SceneError(f"{path}: is dimensionless, got a value with unit {unit!r}")
        if udim != dim:
            raise SceneError(f"{path}: needs a {dim}, got {value!r} (a {udim})")
        return num * factor
    raise SceneError(f"{path}: expected a number, got {type(value).__name__} {value!r}")


def convert(path: str, f: Field, value: Any):
    """The value of a field in SI, or a SceneError naming the field and its type."""
    kind = f.kind
    if kind == "float":
        v = quantity(path, value, f.dim)
        if not math.isfinite(v):
            raise SceneError(f"{path}: must be finite, got {value!r}")
        return v
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise SceneError(f"{path}: expected an integer, got {value!r}")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise SceneError(f"{path}: expected a string, got {value!r}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise SceneError(f"{path}: expected true or false, got {value!r}")
        return value
    if kind == "choice":
        if value not in f.choices:
            raise SceneError(f"{path}: must be one of {', '.join(f.choices)}, got {value!r}")
        return value
    if kind == "list3int":
        if (not isinstance(value, list) or len(value) != 3
                or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in value)):
            raise SceneError(f"{path}: must be {f.rule}, got {value!r}")
        return list(value)
    if kind == "intlist":
        if not isinstance(value, list) or not all(isinstance(v, int) and not isinstance(v, bool)
                                                  for v in value):
            raise SceneError(f"{path}: must be a list of integers, got {value!r}")
        return list(value)
    raise AssertionError(kind)


def parse(path: str, text: str):
    """One value of field `path` from command-line text (sweep -p): typed by
    its declaration; a list field takes brackets with ';' between items."""
    f = lookup(path)
    w = text.strip()
    if f.kind in ("list3int", "intlist"):
        if not (w.startswith("[") and w.endswith("]")):
            raise SceneError(f"{path}: a list, written [a;b;c], got {text!r}")
        items = [v.strip() for v in w[1:-1].split(";") if v.strip()]
        try:
            return [int(v) for v in items]
        except ValueError:
            raise SceneError(f"{path}: must be a list of integers, got {text!r}") from None
    if f.kind == "int":
        try:
            return int(w)
        except ValueError:
            raise SceneError(f"{path}: expected an integer, got {text!r}") from None
    if f.kind == "bool":
        b = {"true": True, "false": False}.get(w.lower())
        if b is None:
            raise SceneError(f"{path}: expected true or false, got {text!r}")
        return b
    if f.kind == "float":
        try:
            return float(w)
        except ValueError:
            return w                     # a number with a unit ("3 mm"), read by convert
    return w


# --- rules ------------------------------------------------------------------------

_CMP = re.compile(r"(>=|<=|>|<) (\S+?)(, or 0)?")
_INTERVAL = re.compile(r"in ([\[(])([^,]+), ([^\])]+)([\])])")
_RANGE = re.compile(r"in (\S+)\.\.(\S+)")
_OPS = {">": lambda a, b: a > b, ">=": lambda a, b: a >= b, "<": lambda a, b: a < b,
        "<=": lambda a, b: a <= b}


def _operand(token, section, scene, refs):
    try:
        return float(token)
    except ValueError:
        path = token if "." in token else f"{section}.{token}"
        s, _, k = path.partition(".")
        v = scene[s][k]
        refs[token] = v
        return v


def rule_holds(rule: str, value, section: str, scene) -> tuple[bool, dict]:
    """Whether a grammar rule holds for value; also the fields it referred to."""
    refs: dict = {}
    m = _CMP.fullmatch(rule)
    if m:
        op, b, or0 = m.groups()
        ok = _OPS[op](value, _operand(b, section, scene, refs)) or (bool(or0) and value == 0)
        return ok, refs
    m = _INTERVAL.fullmatch(rule)
    if m:
        lb, lo, hi, rb = m.groups()
        a, b = _operand(lo, section, scene, refs), _operand(hi, section, scene, refs)
        ok = (value > a if lb == "(" else value >= a) and (value < b if rb == ")" else value <= b)
        return ok, refs
    m = _RANGE.fullmatch(rule)
    if m:
        a, b = _operand(m.group(1), section, scene, refs), _operand(m.group(2), section, scene,
                                                                    refs)
        return a <= value <= b, refs
    raise AssertionError(f"rule {rule!r} is not in the grammar and has no check")


def check_field(path: str, f: Field, value, scene, table=None):
    """Raise SceneError if value breaks the field's rule (its text is the message)."""
    if f.applies is not None:
        other, allowed = f.applies
        s, _, k = other.partition(".")
        if scene[s][k] not in allowed and value != f.default_for(scene.kind):
            raise SceneError(f"{path}: applies where {other} is {_one_of(allowed)}, not "
                             f"{scene[s][k]!r}; got {value!r}")
    _check_rule(path, f, value, scene, table)
    if f.kind == "int" and abs(value) > INT_MAX:
        raise SceneError(f"{path}: must fit LAMMPS' 32-bit integers (|value| <= {INT_MAX}), "
                         f"got {value}")


def _check_rule(path, f, value, scene, table):
    if not f.rule or f.kind in ("list3int", "str", "choice", "bool") and f.check is None:
        return
    if f.check is not None:
        res = f.check(value, scene, table)
        ok, refs = res if isinstance(res, tuple) else (res, {})
    else:
        ok, refs = rule_holds(f.rule, value, path.split(".")[0], scene)
    if not ok:
        shown = f" ({_refs(refs)})" if refs else ""
        raise SceneError(f"{path}: must be {f.rule}{shown}, got {value!r}")


# --- the doc table ----------------------------------------------------------------

_UNIT_OF = {"time": "s", "velocity": "m/s", "compliance": "1/Pa", "temperature": "K",
            "area": "m^2", "length": "m", "pressure": "Pa", "energy/area": "J/m^2", "force/volume^2": "N/m^6",
            "density": "kg/m^3", "pressure/length": "Pa/m"}


def _show(v):
    if v is REQUIRED:
        return "required"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, str):
        return f'"{v}"' if v else '""'
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def table() -> str:
    """The markdown table of every field (doc/scenes.md holds it verbatim)."""
    rows = ["| field | default (disc) | unit | rule | meaning |", "|---|---|---|---|---|"]
    for path, f in fields():
        d = _show(f.default)
        if f.disc is not NOTSET:
            d += f" ({_show(f.disc)})"
        if f.kinds != KINDS:
            d += f" [{f.kinds[0]} only]"
        rule = f.rule
        if f.kind == "choice":
            rule = ", ".join(f.choices)
        if f.applies is not None:
            rule = (rule + "; " if rule else "") + \
                f"only where {f.applies[0]} is {_one_of(f.applies[1])}"
        rows.append(f"| `{path}` | {d} | {_UNIT_OF.get(f.dim, '')} | {rule} | {f.doc} |")
    rows += ["", "Rules across fields (reported under the first name):", ""]
    rows += [f"- `{r.path}`: {r.rule}" for r in SCENE_RULES]
    return "\n".join(rows) + "\n"
