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
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import schema
from .schema import (KINDS, MAX_SHRINKAGE_STRAIN, MAX_STEPS, REQUIRED, SCHEMA,  # noqa: F401
                     SceneError, Field)

GRAVITY = 9.81                  # m/s^2: the self-weight normal stress of a frictional base
WATER_DENSITY = 1000.0          # kg/m^3
WATER_MOLAR_MASS = 0.018015     # kg/mol (Kelvin's law)
GAS_CONSTANT = 8.314462618      # J/(mol K)


# solver presets: the fields each sets unless the scene sets them; dstress is
# given as a fraction of the soil's air-entry suction vg_sa (the scale of S_r s)
PRESETS = {
    "fast": {"mode": "dynamic", "check": 10, "ftol": 1e-5, "dstress_sa": 0.1},
    "balanced": {"mode": "dynamic", "check": 5, "ftol": 1e-6, "dstress_sa": 0.05},
    # 1e-5: at 1e-6 the line searches stall on bonded layers (the 50 mm disc, step 1)
    "accurate": {"mode": "staggered", "ftol": 1e-5, "ftol_pass": 0.0, "dstress_sa": 0.05},
}

BYTES_PER_BOND = 64            # partner tag, r0, work, e_m, T and the pair's cache
MAX_SCENE_BYTES = 1 << 20      # a scene file is a page of TOML


def preset_fields(preset, vg_sa, flow=False):
    """The solver fields that `preset` sets (dstress in Pa from the soil's vg_sa;
    none in a flow scene, whose load step is its time step)."""
    fields = {}
    for key, value in PRESETS[preset].items():
        if key == "dstress_sa":
            if flow:
                continue
            key, value = "dstress", value * vg_sa
        fields[key] = value
    return fields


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
        """A copy with dotted parameters replaced, e.g. {"material.horizon": 0.0022}.

        A parameter that changes a field others apply under (solver.mode)
        drops the scene's own settings that do not apply under its new value
        (the disc's `mass = "block"` of mode dynamic under solver.mode=newton);
        such a setting among the parameters themselves is still an error."""
        raw = copy.deepcopy(self.raw if self.raw is not None else self.data)
        for key, value in params.items():
            section, *keys = key.split(".")
            if not keys:
                raise SceneError(f"{key}: parameters are named section.field")
            node = raw.setdefault(section, {})
            for k in keys[:-1]:
                node = node.setdefault(k, {})
                if not isinstance(node, dict):
                    raise SceneError(f"{key}: {k} is a field, not a table")
            node[keys[-1]] = value
        for path, f in schema.fields(raw.get("scene", {}).get("kind")):
            if f.applies is None or path in params or f.applies[0] not in params:
                continue
            if params[f.applies[0]] not in f.applies[1]:
                section, name = path.split(".")     # such fields are section.field
                raw.get(section, {}).pop(name, None)
        return validate(raw, source=f"{self.source} with {params}")

    def preset_params(self, preset: str) -> dict:
        """The dotted parameters that give this scene's solver every field of
        `preset`, over the scene's own (for with_params or a sweep's points)."""
        if preset not in PRESETS:
            raise SceneError(f"solver.preset: {preset!r} is not a preset "
                             f"(known: {', '.join(PRESETS)})")
        fields = preset_fields(preset, self["material"]["vg_sa"], self["flow"]["enabled"])
        return {f"solver.{k}": v for k, v in fields.items()}

    # derived quantities --------------------------------------------------

    def bulk_shear(self):
        E, nu = self["material"]["youngs_modulus"], self["material"]["poisson_ratio"]
        return E / (3 * (1 - 2 * nu)), E / (2 * (1 + nu))

    def suction_stress(self, s):
        """S_r(s) s (Pa) of the soil's van Genuchten curve, as the plugin computes it."""
        m = self["material"]
        s = np.asarray(s, float)
        n, sa, s1, s2 = m["vg_n"], m["vg_sa"], m["vg_s1"], m["vg_s2"]
        mm = 1.0 - 1.0 / n
        pos = s > 0
        x = np.where(pos, s, sa) / sa
        # log [1 + x^n]^-m without forming x^n above x = 1 (no overflow at any s)
        big = x > 1
        xs = np.where(big, 1.0 / x, x)
        logt = -mm * (np.where(big, n * np.log(x), 0.0) + np.log1p(xs ** n))
        sig = s1 * s + (s2 - s1) * np.exp(np.log(np.where(pos, s, 1.0)) + logt)
        return np.where(pos, sig, 0.0)

    def isotropic_stress(self, s):
        """The stress the soil's isotropic term carries at suction s (Pa), as the
        plugin computes it: S_r(s) s under the paper's law, -K eps_v(s) under
        the BBM law (doc/pair_peri_unsat.md, "Shrinkage laws")."""
        m = self["material"]
        if m["shrinkage"] == "bbm":
            s = np.maximum(np.asarray(s, float), 0.0)
            return (self.bulk_shear()[0] * m["kappa_s"] / (1.0 + m["e0"])
                    * np.log1p(s / m["p_at"]))
        return self.suction_stress(s)

    def max_shrinkage_strain(self):
        """Largest free linear shrinkage strain (isotropic stress / 3K) over the
        ramp, and its suction."""
        lo = self["loading"]
        s = np.linspace(lo["suction_start"], lo["suction_end"], 2001)
        sig = self.isotropic_stress(s)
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

    def flow_parameters(self) -> dict:
        """The flow fix's parameters in SI: mobility k = K_h / (rho_w g), the
        specific storage (default 1/K), the Kelvin suction scale
        S0 = rho_w R T / M_w, the time of one load step."""
        f, lo = self["flow"], self["loading"]
        K, _ = self.bulk_shear()
        return {"porosity": f["porosity"],
                "mobility": f["conductivity"] / (WATER_DENSITY * GRAVITY),
                "storage": f["storage"] or 1.0 / K,
                "evaporation": f["evaporation"], "humidity": f["humidity"],
                "kelvin": WATER_DENSITY * GAS_CONSTANT * f["temperature"] / WATER_MOLAR_MASS,
                "crack_damage": f["crack_damage"],
                "step_time": lo["duration"] / lo["steps"]}

    def n_soil(self) -> int:
        g = self["geometry"]
        return int(math.prod(g["grid"])) if self.kind == "bar" else g["points"]

    def bond_memory(self) -> float:
        """Bytes of bond storage of soil and container (about three times the soil's)."""
        return 3 * self.n_soil() * self.estimated_bonds_per_point() * BYTES_PER_BOND

    def estimated_bonds_per_point(self) -> float:
        g = self["geometry"]
        vol = (g["length"] * g["width"] * g["thickness"] if self.kind == "bar"
               else math.pi * g["diameter"] ** 2 / 4 * g["thickness"])
        return 4.0 / 3.0 * math.pi * self["material"]["horizon"] ** 3 / (vol / self.n_soil())


def _fill(section_path: str, table: dict, given: dict, kind: str) -> dict:
    """The SI values of one (sub-)table: given ones converted, defaults filled."""
    for key in given:
        path = f"{section_path}.{key}"
        if path in schema.RENAMED:
            new = schema.RENAMED[path]
            sec, _, rest = new.rpartition(".")
            raise SceneError(f"{path}: renamed {new} (in a scene file: {rest} under "
                             f"[{sec}])")
        if key not in table:
            raise SceneError(f"{path}: unknown field (known: {', '.join(table)})")
        f = table[key]
        if isinstance(f, Field) and kind not in f.kinds:
            raise SceneError(f"{path}: does not apply to a {kind} scene")
    out = {}
    for key, f in table.items():
        path = f"{section_path}.{key}"
        if not isinstance(f, Field):                      # a sub-table (fracture.soil, ...)
            sub = given.get(key, {})
            if not isinstance(sub, dict):
                raise SceneError(f"[{path}]: must be a table (fields {', '.join(f)})")
            out[key] = _fill(path, f, sub, kind)
        elif kind not in f.kinds:
            continue
        elif key in given:
            out[key] = schema.convert(path, f, given[key])
        elif f.default is REQUIRED:
            raise SceneError(f"{path}: required ({f.rule or f.doc})")
        else:
            out[key] = copy.deepcopy(f.default_for(kind))
    return out


def validate(raw: dict, source: str = "<dict>") -> Scene:
    """Check a raw scene dict (as read from TOML); return a Scene with defaults filled."""
    if not isinstance(raw, dict):
        raise SceneError(f"{source}: a scene is a table of sections")
    for section in raw:
        if section not in SCHEMA:
            raise SceneError(f"[{section}]: unknown section (known: {', '.join(SCHEMA)})")
        if not isinstance(raw[section], dict):
            raise SceneError(f"[{section}]: must be a table")
    kind = raw.get("scene", {}).get("kind")
    if kind not in KINDS:
        raise SceneError(f"scene.kind: must be one of {', '.join(KINDS)}, got {kind!r}")
    data = {section: _fill(section, table, raw.get(section, {}), kind)
            for section, table in SCHEMA.items()}
    preset = data["solver"]["preset"]
    if preset != "none":
        given = raw.get("solver", {})
        for key, value in preset_fields(preset, data["material"]["vg_sa"],
                                        data["flow"]["enabled"]).items():
            if key not in given:
                data["solver"][key] = value
    scene = Scene(data, source, copy.deepcopy(raw))
    for path, f in schema.fields(kind):
        section, *keys = path.split(".")
        table = data[section]
        for k in keys[:-1]:
            table = table[k]
        schema.check_field(path, f, table[keys[-1]], scene, table)
    schema.check_scene_rules(scene)
    return scene


def load(path: str | os.PathLike) -> Scene:
    """Read and validate a scene file."""
    path = Path(path)
    if not path.exists():
        raise SceneError(f"{path}: no such scene file")
    if path.is_dir():
        raise SceneError(f"{path}: is a directory; give a scene file (TOML)")
    if not path.is_file():               # a FIFO would block, /dev/zero never end
        raise SceneError(f"{path}: is not a regular file (a pipe or device?); give a scene "
                         "file (TOML)")
    try:
        with open(path, "rb") as fh:
            blob = fh.read(MAX_SCENE_BYTES + 1)
    except OSError as exc:
        raise SceneError(f"{path}: cannot be read ({exc.strerror})") from None
    if len(blob) > MAX_SCENE_BYTES:
        raise SceneError(f"{path}: is larger than {MAX_SCENE_BYTES // 1024} KiB; a scene file "
                         "is a short TOML text")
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
