"""Scene files: TOML, SI units, validated on load.

A scene declares an experiment: geometry, material, container, loading
protocol, solver settings and outputs.  Numbers are SI (m, Pa, J/m^2, N/m^6);
a string with a unit ("295 mm", "50 MPa", "4 J/m^2") is converted to SI and
checked for the dimension of its field.  Every error names the field and the
rule it breaks (`SceneError`).
"""

from __future__ import annotations

import copy
import math
import os
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

KINDS = ("bar", "disc")

# unit symbols -> (dimension, factor to SI)
UNITS = {
    "m": ("length", 1.0), "cm": ("length", 1e-2), "mm": ("length", 1e-3), "um": ("length", 1e-6),
    "Pa": ("pressure", 1.0), "kPa": ("pressure", 1e3), "MPa": ("pressure", 1e6),
    "GPa": ("pressure", 1e9),
    "J/m^2": ("energy/area", 1.0), "N/m": ("energy/area", 1.0), "mJ/m^2": ("energy/area", 1e-3),
    "N/m^6": ("force/volume^2", 1.0),
    "kg/m^3": ("density", 1.0),
    "Pa*m^0.5": ("toughness", 1.0), "kPa*m^0.5": ("toughness", 1e3),
    "Pa/m": ("pressure/length", 1.0), "kPa/mm": ("pressure/length", 1e6),
    "MPa/m": ("pressure/length", 1e6), "GPa/m": ("pressure/length", 1e9),
}


MAX_STEPS = 1_000_000
GRAVITY = 9.81                  # m/s^2: the self-weight normal stress of a frictional base
MAX_SHRINKAGE_STRAIN = 0.05     # the model is small-strain
# names the driver gives its own files in a run directory
RESERVED_NAMES = {"result", "results", "steps", "metrics", "log", "sweep", "maps", "dumps"}
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_+.-]{0,63}")


class SceneError(ValueError):
    """A scene field breaks a rule; the message names the field and the rule."""


# field spec: (kind, dimension or choices, default, rule)
#   kind: "float" (SI number, dimension for unit strings), "int", "str", "bool",
#         "choice", "list3int", "intlist"
#   default: value, or REQUIRED
REQUIRED = object()

SCHEMA: dict[str, dict[str, tuple]] = {
    "scene": {
        "name": ("str", None, REQUIRED, "1-64 letters, digits, '_', '-', '+' or '.', starting "
                 "with a letter or digit (it names files)"),
        "kind": ("choice", KINDS, REQUIRED, "bar or disc"),
        "seed": ("int", None, 1, ">= 0"),
        "description": ("str", None, "", ""),
    },
    "geometry": {
        # bar
        "length": ("float", "length", 0.295, "> 0"),
        "width": ("float", "length", 0.012, "> 0"),
        "thickness": ("float", "length", 0.003, "> 0"),
        "grid": ("list3int", None, [196, 7, 2], "three positive integers nx ny nz"),
        # disc
        "diameter": ("float", "length", 0.118, "> 0"),
        "points": ("int", None, 23000, ">= 100"),
        "radius_min": ("float", "length", 0.0005, "> 0"),
        "radius_max": ("float", "length", 0.001, ">= radius_min"),
    },
    "material": {
        "youngs_modulus": ("float", "pressure", 50e6, "> 0"),
        "poisson_ratio": ("float", None, 0.33, "in (-1, 0.5)"),
        "horizon": ("float", "length", 0.003, "> the largest point spacing"),
        "density": ("float", "density", 1800.0, "> 0"),
        "vg_sa": ("float", "pressure", 20e3, "> 0"),
        "vg_n": ("float", None, 2.0, "> 1"),
        "vg_s1": ("float", None, 0.0, "in [0, 1]"),
        "vg_s2": ("float", None, 1.0, "in [vg_s1, 1]"),
        "influence": ("choice", ("inverse", "unit", "gaussian"), "inverse", ""),
    },
    "fracture": {
        "energy": ("float", "energy/area", 0.98, ">= 0 (0 = off)"),
        "critical_stretch": ("float", None, 3.8e-4, ">= 0 (0 = off)"),
        "adhesion_energy": ("float", "energy/area", 0.0, ">= 0 (0 = off)"),
        "adhesion_stretch": ("float", None, 0.0, ">= 0 (0 = off)"),
        "wall_energy": ("float", "energy/area", 0.0, ">= 0 (0 = off)"),
        "wall_stretch": ("float", None, 1.9e-4, ">= 0 (0 = off)"),
        "sequential": ("float", None, 0.01, "in (0, 1]"),
        "select": ("choice", ("global", "local"), "global", ""),
        "scatter": ("choice", ("none", "weibull", "normal"), "none",
                    "per-bond strength factor of soil-soil bonds (seeded by scene.seed)"),
        "scatter_value": ("float", None, 0.0, "Weibull modulus >= 1, or normal CoV in (0, 0.3]"),
    },
    "container": {
        "bed": ("bool", None, True, ""),
        "notches": ("int", None, 5, ">= 0"),
        "notch_width": ("float", "length", 0.003, "> 0"),
        "notch_style": ("choice", ("strip", "ridge"), "strip",
                        "strip: bed points bonded to the soil's base; ridge: rigid ridges "
                        "across the width, into the soil"),
        "notch_height": ("float", None, 1.0, "in (0, 1]: the ridges' height as a fraction of "
                         "the soil thickness"),
        "walls": ("bool", None, True, ""),
        "spacing": ("float", "length", 0.0, ">= 0 (0 = the soil spacing)"),
        "adhesion_horizon": ("float", "length", 0.0, ">= 0 and <= material.horizon (0 = the "
                             "soil's horizon): reach of the soil-base adhesion bonds"),
        "base": ("choice", ("bonded", "frictional"), "bonded",
                 "bonded: the disc's base plate bonded to the soil (adhesion bonds; the bar's "
                 "bed as its notches say); frictional: the base plate in contact only and the "
                 "soil's bottom layer sliding on the base (fix peri/unsat/friction)"),
        "base_stiffness": ("float", "pressure/length", 0.0,
                           ">= 0 (0 = G / the soil's spacing): shear stiffness of a frictional "
                           "base"),
        "base_cohesion": ("float", "pressure", 0.0, ">= 0: shear strength of a frictional base "
                          "(interface cohesion)"),
        "base_friction": ("float", None, 0.0, ">= 0: friction coefficient of a frictional base, "
                          "on the self-weight rho g thickness"),
        "base_normal_stiffness": ("float", "pressure/length", 0.0,
                                  ">= 0 (0 = contact only): normal stiffness of an adhesive "
                                  "frictional base, holding the bottom layer to the base"),
    },
    "contact": {
        "enabled": ("bool", None, True, ""),
        "c_sh": ("float", "force/volume^2", 2.5e19, "> 0"),
        "r_sh": ("float", "length", 0.00075, "> 0 and <= material.horizon"),
    },
    "loading": {
        "suction_start": ("float", "pressure", 0.0, ">= 0"),
        "suction_end": ("float", "pressure", 250e3, ">= suction_start"),
        "steps": ("int", None, 250, f"in 1..{MAX_STEPS}"),
    },
    "solver": {
        "preset": ("choice", ("none", "fast", "balanced", "accurate"), "none",
                   "fills the solver fields the scene does not set (PRESETS; measured cost "
                   "and error in doc/peri_unsat_relax.md)"),
        "mode": ("choice", ("staggered", "single", "dynamic"), "staggered",
                 "staggered/single: quasi-static minimisation; dynamic: damped explicit dynamics"),
        "check": ("int", None, 10, ">= 1 (mode dynamic: dynamics steps between bond checks)"),
        "mass": ("choice", ("adr", "physical"), "adr",
                 "mode dynamic: fictitious masses (adaptive dynamic relaxation) or rho V"),
        "ftol": ("float", None, 1e-6, "> 0"),
        "dmax_fraction": ("float", None, 0.01, "in (0, 0.5]"),
        "passes": ("int", None, 1000, ">= 1"),
        "maxiter": ("int", None, 20000, ">= 1 (minimizer iterations per relaxation)"),
        "warm": ("bool", None, True, "start each load step from the extrapolated displacement"),
        "ftol_pass": ("float", None, 0.0, ">= ftol, or 0 (= ftol): tolerance between break passes"),
        "adapt": ("float", None, 0.0, ">= 0 (0 = off): sub-step while a bond would pass 1 + adapt"),
        "dstress": ("float", "pressure", 0.0, ">= 0 (0 = off): equal sub-steps raising the suction "
                    "stress S_r s by at most this (not with adapt)"),
        "min_style": ("choice", ("cg", "sd", "fire"), "cg", ""),
        "nprocs": ("int", None, 1, ">= 1"),
    },
    "output": {
        "dump_every": ("int", None, 10, ">= 1"),
        "map_steps": ("intlist", None, [], "load steps in 1..steps"),
        "amplification": ("float", None, 15.0, "> 0"),
    },
}

# fields that only make sense for one kind
KIND_FIELDS = {
    "bar": {"geometry": {"length", "width", "thickness", "grid"},
            "container": {"bed", "notches", "notch_width", "notch_style", "notch_height",
                          "walls", "spacing", "adhesion_horizon", "base", "base_stiffness",
                          "base_cohesion", "base_friction", "base_normal_stiffness"}},
    "disc": {"geometry": {"diameter", "thickness", "points", "radius_min", "radius_max"},
             "container": {"bed", "walls", "spacing", "adhesion_horizon", "base",
                           "base_stiffness", "base_cohesion", "base_friction",
                           "base_normal_stiffness"}},
}

DISC_DEFAULTS = {
    "geometry": {"thickness": 0.004},
    "material": {"youngs_modulus": 30e6, "poisson_ratio": 0.3, "horizon": 0.003},
    "loading": {"suction_end": 4e6, "steps": 200},
    "output": {"amplification": 5.0},
}

# solver presets: the fields each sets unless the scene sets them; dstress is
# given as a fraction of the soil's air-entry suction vg_sa (the scale of S_r s)
PRESETS = {
    "fast": {"mode": "dynamic", "check": 10, "ftol": 1e-5, "dstress_sa": 0.1},
    "balanced": {"mode": "dynamic", "check": 5, "ftol": 1e-6, "dstress_sa": 0.05},
    # 1e-5: at 1e-6 the line searches stall on bonded layers (the 50 mm disc, step 1)
    "accurate": {"mode": "staggered", "ftol": 1e-5, "ftol_pass": 0.0, "dstress_sa": 0.05},
}

BYTES_PER_BOND = 64      # partner tag, r0, work, e_m, T and the pair's cache


def _parse_quantity(field: str, value: Any, dimension: str | None) -> float:
    if isinstance(value, bool):
        raise SceneError(f"{field}: expected a number, got {value!r}")
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        m = re.fullmatch(r"\s*([-+0-9.eE]+)\s*([A-Za-z/^*.0-9]+)?\s*", value)
        if not m:
            raise SceneError(f"{field}: cannot read {value!r} as a number with a unit")
        try:
            num = float(m.group(1))
        except ValueError:
            raise SceneError(f"{field}: cannot read {value!r} as a number with a unit") from None
        unit = m.group(2)
        if unit is None:
            return num
        if unit not in UNITS:
            raise SceneError(f"{field}: unknown unit {unit!r} (known: {', '.join(UNITS)})")
        dim, factor = UNITS[unit]
        if dimension is None:
            raise SceneError(f"{field}: is dimensionless, got a value with unit {unit!r}")
        if dim != dimension:
            raise SceneError(f"{field}: needs a {dimension}, got {value!r} (a {dim})")
        return num * factor
    raise SceneError(f"{field}: expected a number, got {type(value).__name__} {value!r}")


def _check_type(field: str, spec: tuple, value: Any):
    kind, extra, _default, rule = spec
    if kind == "float":
        v = _parse_quantity(field, value, extra)
        if not math.isfinite(v):
            raise SceneError(f"{field}: must be finite, got {value!r}")
        return v
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise SceneError(f"{field}: expected an integer, got {value!r}")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise SceneError(f"{field}: expected a string, got {value!r}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise SceneError(f"{field}: expected true or false, got {value!r}")
        return value
    if kind == "choice":
        if value not in extra:
            raise SceneError(f"{field}: must be one of {', '.join(extra)}, got {value!r}")
        return value
    if kind == "list3int":
        if (not isinstance(value, list) or len(value) != 3
                or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in value)):
            raise SceneError(f"{field}: must be {rule}, got {value!r}")
        return list(value)
    if kind == "intlist":
        if not isinstance(value, list) or not all(isinstance(v, int) and not isinstance(v, bool)
                                                  for v in value):
            raise SceneError(f"{field}: must be a list of integers, got {value!r}")
        return list(value)
    raise AssertionError(kind)


def _available_memory() -> int:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


@dataclass
class Scene:
    """A validated scene: `data[section][field]` in SI units."""

    data: dict
    source: str = "<dict>"
    raw: dict | None = None     # the scene as given (before defaults and presets)

    def __getitem__(self, section):
        return self.data[section]

    @property
    def name(self):
        return self.data["scene"]["name"]

    @property
    def kind(self):
        return self.data["scene"]["kind"]

    def with_params(self, params: dict) -> "Scene":
        """A copy with dotted parameters replaced, e.g. {"material.horizon": 0.0022}."""
        raw = copy.deepcopy(self.raw if self.raw is not None else self.data)
        for key, value in params.items():
            section, _, field = key.partition(".")
            if not field:
                raise SceneError(f"{key}: parameters are named section.field")
            raw.setdefault(section, {})[field] = value
        return validate(raw, source=f"{self.source} with {params}")

    # derived quantities --------------------------------------------------

    def bulk_shear(self):
        E, nu = self["material"]["youngs_modulus"], self["material"]["poisson_ratio"]
        return E / (3 * (1 - 2 * nu)), E / (2 * (1 + nu))

    def suction_stress(self, s):
        """S_r(s) s (Pa) of the soil's van Genuchten curve, as the plugin computes it."""
        m = self["material"]
        s = np.asarray(s, float)
        mm = 1.0 - 1.0 / m["vg_n"]
        sr = m["vg_s1"] + (m["vg_s2"] - m["vg_s1"]) * (1.0 + (s / m["vg_sa"]) ** m["vg_n"]) ** -mm
        return np.where(s > 0, sr * s, 0.0)

    def max_shrinkage_strain(self):
        """Largest free-shrinkage strain S_r s / (3K) over the ramp, and its suction."""
        lo = self["loading"]
        s = np.linspace(lo["suction_start"], lo["suction_end"], 2001)
        sig = self.suction_stress(s)
        k = int(np.argmax(sig))
        return float(sig[k] / (3.0 * self.bulk_shear()[0])), float(s[k])

    def spacing(self) -> float:
        """Largest point spacing of the soil discretisation (m)."""
        g = self["geometry"]
        if self.kind == "bar":
            nx, ny, nz = g["grid"]
            return max(g["length"] / nx, g["width"] / ny, g["thickness"] / nz)
        return 2 * g["radius_max"]

    def base_friction(self) -> dict:
        """The frictional base's interface in SI: shear stiffness kt (Pa/m; the
        default G / spacing), cohesion c and the normal stress sn = rho g t of
        the layer's self-weight (Pa), strength tau = c + mu sn."""
        c, m, g = self["container"], self["material"], self["geometry"]
        _, G = self.bulk_shear()
        kt = c["base_stiffness"] or G / self.spacing()
        sn = m["density"] * GRAVITY * g["thickness"]
        return {"stiffness": kt, "normal_stiffness": c["base_normal_stiffness"],
                "cohesion": c["base_cohesion"], "friction": c["base_friction"],
                "normal": sn, "strength": c["base_cohesion"] + c["base_friction"] * sn}

    def n_soil(self) -> int:
        g = self["geometry"]
        return int(math.prod(g["grid"])) if self.kind == "bar" else g["points"]

    def estimated_bonds_per_point(self) -> float:
        g = self["geometry"]
        vol = (g["length"] * g["width"] * g["thickness"] if self.kind == "bar"
               else math.pi * g["diameter"] ** 2 / 4 * g["thickness"])
        return 4.0 / 3.0 * math.pi * self["material"]["horizon"] ** 3 / (vol / self.n_soil())


def validate(raw: dict, source: str = "<dict>") -> Scene:
    """Check a raw scene dict (as read from TOML); return a Scene with defaults filled."""
    if not isinstance(raw, dict):
        raise SceneError(f"{source}: a scene is a table of sections")
    for section in raw:
        if section not in SCHEMA:
            raise SceneError(f"[{section}]: unknown section (known: {', '.join(SCHEMA)})")
        if not isinstance(raw[section], dict):
            raise SceneError(f"[{section}]: must be a table")
    head = raw.get("scene", {})
    kind = head.get("kind")
    if kind not in KINDS:
        raise SceneError(f"scene.kind: must be one of {', '.join(KINDS)}, got {kind!r}")

    data: dict[str, dict] = {}
    for section, fields in SCHEMA.items():
        given = raw.get(section, {})
        for key in given:
            if key not in fields:
                raise SceneError(f"{section}.{key}: unknown field (known: {', '.join(fields)})")
            allowed = KIND_FIELDS.get(kind, {}).get(section)
            if allowed is not None and key not in allowed:
                raise SceneError(f"{section}.{key}: does not apply to a {kind} scene")
        out = {}
        allowed = KIND_FIELDS.get(kind, {}).get(section)
        for key, spec in fields.items():
            if allowed is not None and key not in allowed:
                continue
            if key in given:
                out[key] = _check_type(f"{section}.{key}", spec, given[key])
            elif spec[2] is REQUIRED:
                raise SceneError(f"{section}.{key}: required ({spec[3]})")
            else:
                default = DISC_DEFAULTS.get(section, {}).get(key, spec[2]) if kind == "disc" \
                    else spec[2]
                out[key] = copy.deepcopy(default)
        data[section] = out

    preset = data["solver"]["preset"]
    if preset != "none":
        given = raw.get("solver", {})
        for key, value in PRESETS[preset].items():
            if key == "dstress_sa":
                key, value = "dstress", value * data["material"]["vg_sa"]
            if key not in given:
                data["solver"][key] = value
    scene = Scene(data, source, copy.deepcopy(raw))
    _check_rules(scene)
    return scene


def _positive(scene, fields):
    for f in fields:
        s, k = f.split(".")
        if k in scene[s] and not scene[s][k] > 0:
            raise SceneError(f"{f}: must be > 0, got {scene[s][k]!r}")


def _nonnegative(scene, fields):
    for f in fields:
        s, k = f.split(".")
        if k in scene[s] and not scene[s][k] >= 0:
            raise SceneError(f"{f}: must be >= 0, got {scene[s][k]!r}")


def _check_rules(scene: Scene):
    g, m, fr = scene["geometry"], scene["material"], scene["fracture"]
    if scene.kind == "bar":
        _positive(scene, ["geometry.length", "geometry.width", "geometry.thickness",
                          "container.notch_width"])
        nh = scene["container"]["notch_height"]
        if not 0 < nh <= 1:
            raise SceneError(f"container.notch_height: must be in (0, 1], got {nh}")
    else:
        _positive(scene, ["geometry.diameter", "geometry.thickness", "geometry.radius_min",
                          "geometry.radius_max"])
        if g["radius_max"] < g["radius_min"]:
            raise SceneError(f"geometry.radius_max: must be >= radius_min ({g['radius_min']}), "
                             f"got {g['radius_max']}")
        if g["points"] < 100:
            raise SceneError(f"geometry.points: must be >= 100, got {g['points']}")
    _positive(scene, ["material.youngs_modulus", "material.horizon", "material.density",
                      "material.vg_sa", "contact.c_sh", "contact.r_sh", "solver.ftol"])
    if not -1.0 < m["poisson_ratio"] < 0.5:
        raise SceneError(f"material.poisson_ratio: must be in (-1, 0.5), got {m['poisson_ratio']}")
    if not m["vg_n"] > 1:
        raise SceneError(f"material.vg_n: must be > 1, got {m['vg_n']}")
    if not 0 <= m["vg_s1"] <= 1:
        raise SceneError(f"material.vg_s1: must be in [0, 1], got {m['vg_s1']}")
    if not m["vg_s1"] <= m["vg_s2"] <= 1:
        raise SceneError(f"material.vg_s2: must be in [vg_s1, 1], got {m['vg_s2']}")
    _nonnegative(scene, ["fracture.energy", "fracture.critical_stretch", "fracture.adhesion_energy",
                         "fracture.adhesion_stretch", "fracture.wall_energy",
                         "fracture.wall_stretch", "loading.suction_start", "container.notches",
                         "container.spacing", "scene.seed", "container.base_stiffness",
                         "container.base_cohesion", "container.base_friction",
                         "container.base_normal_stiffness"])
    if fr["scatter"] == "weibull" and not fr["scatter_value"] >= 1:
        raise SceneError(f"fracture.scatter_value: a Weibull modulus must be >= 1, got "
                         f"{fr['scatter_value']}")
    if fr["scatter"] == "normal" and not 0 < fr["scatter_value"] <= 0.3:
        raise SceneError(f"fracture.scatter_value: a coefficient of variation must be in (0, 0.3], "
                         f"got {fr['scatter_value']}")
    if not 0 < fr["sequential"] <= 1:
        raise SceneError(f"fracture.sequential: must be in (0, 1], got {fr['sequential']}")
    name = scene["scene"]["name"]
    if not _NAME.fullmatch(name) or ".." in name:
        raise SceneError(f"scene.name: must be {SCHEMA['scene']['name'][3]}, got {name!r}")
    if name.lower() in RESERVED_NAMES:
        raise SceneError(f"scene.name: {name!r} is the name of a file the driver writes in a run "
                         f"directory; choose another (reserved: {', '.join(sorted(RESERVED_NAMES))})")
    lo = scene["loading"]
    if lo["suction_end"] < lo["suction_start"]:
        raise SceneError(f"loading.suction_end: must be >= suction_start ({lo['suction_start']}), "
                         f"got {lo['suction_end']}")
    if not 1 <= lo["steps"] <= MAX_STEPS:
        raise SceneError(f"loading.steps: must be in 1..{MAX_STEPS}, got {lo['steps']}")
    ah = scene["container"]["adhesion_horizon"]
    if not 0 <= ah <= m["horizon"]:
        raise SceneError(f"container.adhesion_horizon: must be in [0, material.horizon = "
                         f"{m['horizon']}], got {ah}")
    c = scene["container"]
    if c["base"] == "bonded":
        for f in ("base_stiffness", "base_cohesion", "base_friction", "base_normal_stiffness"):
            if c[f] != 0:
                raise SceneError(f"container.{f}: applies to a frictional base (container.base = "
                                 f"\"frictional\"), not to a bonded one; got {c[f]}")
    elif not c["bed"]:
        raise SceneError("container.base: a frictional base needs the base (container.bed = "
                         "true)")
    sv = scene["solver"]
    if sv["ftol_pass"] != 0 and not sv["ftol_pass"] >= sv["ftol"]:
        raise SceneError(f"solver.ftol_pass: must be >= solver.ftol ({sv['ftol']}) or 0, got "
                         f"{sv['ftol_pass']}")
    if not sv["adapt"] >= 0:
        raise SceneError(f"solver.adapt: must be >= 0, got {sv['adapt']}")
    if not sv["dstress"] >= 0:
        raise SceneError(f"solver.dstress: must be >= 0, got {sv['dstress']}")
    if sv["dstress"] > 0 and sv["adapt"] > 0:
        raise SceneError("solver.dstress: dstress and adapt both sub-step the load; set one "
                         f"of them to 0 (got dstress {sv['dstress']}, adapt {sv['adapt']})")
    if sv["mode"] == "dynamic":
        for f in ("adapt", "ftol_pass"):
            if sv[f] != 0:
                raise SceneError(f"solver.{f}: applies to the quasi-static modes (staggered, "
                                 f"single), not to mode dynamic; got {sv[f]}")
    else:
        for f in ("check", "mass"):
            if sv[f] != SCHEMA["solver"][f][2]:
                raise SceneError(f"solver.{f}: applies to mode dynamic only (mode is "
                                 f"{sv['mode']}); got {sv[f]!r}")
    if not 0 < sv["dmax_fraction"] <= 0.5:
        raise SceneError(f"solver.dmax_fraction: must be in (0, 0.5], got {sv['dmax_fraction']}")
    for f in ("passes", "nprocs", "maxiter", "check"):
        if sv[f] < 1:
            raise SceneError(f"solver.{f}: must be >= 1, got {sv[f]}")
    out = scene["output"]
    if out["dump_every"] < 1:
        raise SceneError(f"output.dump_every: must be >= 1, got {out['dump_every']}")
    bad = [k for k in out["map_steps"] if not 1 <= k <= lo["steps"]]
    if bad:
        raise SceneError(f"output.map_steps: must be load steps in 1..{lo['steps']}, got {bad}")
    bad = [k for k in out["map_steps"] if k % out["dump_every"] and k != lo["steps"]]
    if bad:
        raise SceneError(f"output.map_steps: must be dumped steps (multiples of dump_every = "
                         f"{out['dump_every']}, or the last step), got {bad}")
    _positive(scene, ["output.amplification"])

    if scene["contact"]["r_sh"] > m["horizon"]:
        raise SceneError(f"contact.r_sh: must be <= material.horizon ({m['horizon']:.4g} m): the "
                         f"contact radius is a short-range distance, got {scene['contact']['r_sh']:.4g} m")
    strain, at = scene.max_shrinkage_strain()
    if strain > MAX_SHRINKAGE_STRAIN:
        raise SceneError(f"material.youngs_modulus: the free-shrinkage strain S_r s / (3K) reaches "
                         f"{strain:.3g} at suction {at:.4g} Pa; the model is small-strain and needs "
                         f"<= {MAX_SHRINKAGE_STRAIN}: raise the modulus (now "
                         f"{m['youngs_modulus']:.4g} Pa) or lower loading.suction_end")

    spacing = scene.spacing()
    if m["horizon"] <= spacing:
        raise SceneError(f"material.horizon: must exceed the largest point spacing {spacing:.4g} m, "
                         f"got {m['horizon']:.4g} m")
    # memory: bond storage of soil and container (about twice the soil)
    need = 3 * scene.n_soil() * scene.estimated_bonds_per_point() * BYTES_PER_BOND
    avail = _available_memory()
    if need > 0.8 * avail:
        raise SceneError(f"geometry: {scene.n_soil()} points with about "
                         f"{scene.estimated_bonds_per_point():.0f} bonds each need ~{need / 2**30:.1f}"
                         f" GiB, more than 80 % of the {avail / 2**30:.1f} GiB available")


def load(path: str | os.PathLike) -> Scene:
    """Read and validate a scene file."""
    path = Path(path)
    if not path.exists():
        raise SceneError(f"{path}: no such scene file")
    if path.is_dir():
        raise SceneError(f"{path}: is a directory; give a scene file (TOML)")
    try:
        blob = path.read_bytes()
    except OSError as exc:
        raise SceneError(f"{path}: cannot be read ({exc.strerror})") from None
    if b"\0" in blob:
        raise SceneError(f"{path}: is a binary file, not a scene file (TOML text)")
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SceneError(f"{path}: is not UTF-8 text (byte {exc.start}); a scene file is TOML "
                         "in UTF-8") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from None
    return validate(raw, source=str(path))
