"""Scenes: rules, units, presets, geometry, the input writer and the field table."""

import json
import subprocess
import sys

import numpy as np
import pytest

from pydriver import geometry, inputs
from pydriver.scene import SceneError, load, validate
from builders import DATA, REPO


def bar(**sections):
    raw = {"scene": {"name": "b", "kind": "bar"}}
    for k, v in sections.items():
        raw[k] = v
    return raw


BAD = {
    "unknown_section": ({**bar(), "materials": {}}, "[materials]: unknown section"),
    "unknown_field": (bar(material={"youngs": 1}), "material.youngs: unknown field"),
    "missing_name": ({"scene": {"kind": "bar"}}, "scene.name: required"),
    "bad_kind": ({"scene": {"name": "x", "kind": "slab"}}, "scene.kind: must be one of bar, disc"),
    "wrong_type": (bar(loading={"steps": "many"}), "loading.steps: expected an integer"),
    "wrong_unit": (bar(geometry={"length": "3 kPa"}), "geometry.length: needs a length, got '3 kPa'"),
    "unknown_unit": (bar(geometry={"length": "3 furlong"}), "geometry.length: unknown unit 'furlong'"),
    "unit_on_dimensionless": (bar(material={"poisson_ratio": "0.3 mm"}),
                              "material.poisson_ratio: is dimensionless"),
    "negative_thickness": (bar(geometry={"thickness": -0.003}), "geometry.thickness: must be > 0"),
    "horizon_below_spacing": (bar(material={"horizon": "1 mm"}),
                              "material.horizon: must be > the largest point spacing"),
    "too_many_points": (bar(geometry={"grid": [20000, 2000, 200]}), "GiB"),
    "poisson": (bar(material={"poisson_ratio": 0.5}), "material.poisson_ratio: must be in (-1, 0.5)"),
    "vg_n": (bar(material={"vg_n": 1.0}), "material.vg_n: must be > 1"),
    "vg_s2": (bar(material={"vg_s1": 0.5, "vg_s2": 0.4}), "material.vg_s2: must be in [vg_s1, 1]"),
    "suction_order": (bar(loading={"suction_start": 5e3, "suction_end": 1e3}),
                      "loading.suction_end: must be >= suction_start"),
    "steps": (bar(loading={"steps": 0}), "loading.steps: must be in 1..1000000, got 0"),
    "map_steps": (bar(output={"map_steps": [0, 300]}), "output.map_steps: must be load steps in 1..steps (steps = 250)"),
    "map_not_dumped": (bar(output={"map_steps": [15], "dump_every": 10}),
                       "output.map_steps: must be dumped steps"),
    "negative_energy": (bar(fracture={"soil": {"energy": -1.0}}),
                        "fracture.soil.energy: must be >= 0"),
    "negative_wall_stretch": (bar(fracture={"wall": {"critical_stretch": -1e-4}}),
                              "fracture.wall.critical_stretch: must be >= 0"),
    "renamed": (bar(fracture={"wall_stretch": 1e-4}),
                "fracture.wall_stretch: renamed fracture.wall.critical_stretch"),
    "pair_not_a_table": (bar(fracture={"soil": 3}), "[fracture.soil]: must be a table"),
    "sequential": (bar(fracture={"sequential": 0.0}), "fracture.sequential: must be in (0, 1]"),
    "grid": (bar(geometry={"grid": [10, 0, 2]}), "geometry.grid: must be three positive integers"),
    "disc_field_in_bar": (bar(geometry={"diameter": 0.1}),
                          "geometry.diameter: does not apply to a bar scene"),
    "radius_order": ({"scene": {"name": "d", "kind": "disc"},
                      "geometry": {"radius_min": 0.001, "radius_max": 0.0005}},
                     "geometry.radius_max: must be >= radius_min"),
    "dmax": (bar(solver={"dmax_fraction": 0.9}), "solver.dmax_fraction: must be in (0, 0.5]"),
    "bool": (bar(contact={"enabled": "yes"}), "contact.enabled: expected true or false"),
    "preset": (bar(solver={"preset": "quick"}), "solver.preset: must be one of none, fast"),
    "dynamic_with_adapt": (bar(solver={"mode": "dynamic", "adapt": 0.1}),
                           "solver.adapt: applies where solver.mode is staggered, single or newton, not 'dynamic'"),
    "check_without_dynamic": (bar(solver={"check": 5}),
                              "solver.check: applies where solver.mode is dynamic, not 'staggered'"),
    "dstress_with_adapt": (bar(solver={"dstress": "2 kPa", "adapt": 0.1}),
                           "solver.dstress: dstress and adapt both sub-step the load"),
    "dstress_unit": (bar(solver={"dstress": "2 mm"}), "solver.dstress: needs a pressure"),
    "adhesion_horizon": (bar(container={"adhesion_horizon": "4 mm"}),
                         "container.adhesion_horizon: must be in [0, material.horizon"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_scene_rule(case):
    raw, message = BAD[case]
    with pytest.raises(SceneError) as exc:
        validate(raw)
    assert message in str(exc.value)


def test_units_convert_to_si():
    s = validate(bar(geometry={"length": "295 mm"}, material={"youngs_modulus": "50 MPa"},
                     fracture={"soil": {"energy": "4 mJ/m^2"}}))
    assert s["geometry"]["length"] == pytest.approx(0.295)
    assert s["material"]["youngs_modulus"] == 50e6
    assert s["fracture"]["soil"]["energy"] == pytest.approx(4e-3)


def test_presets_fill_only_the_solver_fields_a_scene_leaves_unset():
    fast = validate(bar(solver={"preset": "fast"}, material={"vg_sa": "30 kPa"}))["solver"]
    assert (fast["mode"], fast["check"], fast["ftol"]) == ("dynamic", 10, 1e-5)
    assert fast["dstress"] == pytest.approx(3e3)           # 0.1 vg_sa
    acc = validate(bar(solver={"preset": "accurate", "ftol": 1e-7}))["solver"]
    assert (acc["mode"], acc["ftol"], acc["dstress"]) == ("staggered", 1e-7, pytest.approx(1e3))
    # a sweep over presets starts from the scene as given, not from its resolved fields
    base = validate(bar(loading={"steps": 20}))
    assert base["solver"]["mode"] == "staggered"
    assert base.with_params({"solver.preset": "balanced"})["solver"]["mode"] == "dynamic"
    assert validate(bar())["solver"]["dstress"] == 0.0


def test_a_mode_parameter_drops_the_scenes_settings_of_the_other_modes():
    # a dynamic scene with dynamic-only settings (the disc's block masses)
    # switched to another mode by a parameter: those settings do not apply
    # there and fall back to their defaults; other fields stay the scene's
    sc = validate(bar(solver={"mode": "dynamic", "mass": "block", "check": 5, "ftol": 1e-7}))
    newton = sc.with_params({"solver.mode": "newton"})["solver"]
    assert (newton["mode"], newton["mass"], newton["check"]) == ("newton", "adr", 10)
    assert newton["ftol"] == 1e-7
    back = sc.with_params({"solver.mode": "dynamic"})["solver"]
    assert (back["mass"], back["check"]) == ("block", 5)
    # a parameter that does not apply under the mode given with it is an error
    with pytest.raises(SceneError, match="solver.mass: applies where solver.mode is dynamic"):
        sc.with_params({"solver.mode": "newton", "solver.mass": "block"})
    # the shipped disc: block masses in mode dynamic, the equilibrium path by one parameter
    disc = load(REPO / "inputs" / "disc.toml")
    assert disc["solver"]["mass"] == "block"
    assert disc.with_params({"solver.mode": "newton"})["solver"]["mode"] == "newton"


def test_preset_params_set_every_field_of_the_preset_over_the_scenes_own():
    # the scene sets ftol itself; the preset's parameters override it (the
    # benchmarks compare presets on shipped scenes), with dstress from vg_sa
    sc = validate(bar(solver={"mode": "staggered", "ftol": 1e-7}, material={"vg_sa": "30 kPa"}))
    params = sc.preset_params("balanced")
    assert params == {"solver.mode": "dynamic", "solver.check": 5, "solver.ftol": 1e-6,
                      "solver.dstress": pytest.approx(1.5e3)}
    solver = sc.with_params(params)["solver"]
    assert (solver["mode"], solver["check"], solver["ftol"]) == ("dynamic", 5, 1e-6)
    with pytest.raises(SceneError, match="'quick' is not a preset"):
        sc.preset_params("quick")


def test_adhesion_horizon_sets_the_reach_of_soil_base_bonds(tmp_path):
    from pydriver import geometry as geo
    sc = validate(bar(container={"adhesion_horizon": "1.5 mm"}))
    text = inputs.input_text(sc, geo.build(sc), "b.data")
    assert "pair_coeff      1 3 1500\n" in text
    text = inputs.input_text(validate(bar()), geo.build(validate(bar())), "b.data")
    assert f"pair_coeff      1 3 {validate(bar())['material']['horizon'] * 1e6:g}\n" in text


def test_frictional_base_writes_the_friction_fix_with_its_interface_in_micro_units():
    """container.base = frictional: the disc's base plate becomes contact-only
    (type 2) and the soil's bottom layer carries fix peri/unsat/friction with
    kt (default G / spacing), tau = c + mu rho g t, in kPa/um and kPa."""
    from pydriver import geometry as geo
    raw = {"scene": {"name": "d", "kind": "disc"},
           "geometry": {"diameter": "12 mm", "points": 300},
           "container": {"base": "frictional", "base_cohesion": "5 kPa", "base_friction": 0.5}}
    sc = validate(raw)
    g = geo.build(sc)
    assert not np.any(g.types == geo.ANCHOR) and np.any(g.types == geo.BED)
    text = inputs.input_text(sc, g, "d.data")
    line = next(ln for ln in text.splitlines() if "peri/unsat/friction" in ln).split()
    kw = dict(zip(line[4::2], map(float, line[5::2])))
    E, nu, t = 30e6, 0.3, 0.004
    G = E / (2 * (1 + nu))
    assert line[2] == "soil" and kw["base"] == 0.0
    assert kw["layer"] == pytest.approx(g.info["rmin"] * 1e6)
    assert kw["stiffness"] == pytest.approx(G / (2 * 0.001) * 1e-9)     # spacing 2 radius_max
    assert kw["cohesion"] == pytest.approx(5.0) and kw["friction"] == 0.5
    assert kw["normal"] == pytest.approx(1800 * 9.81 * t * 1e-3)
    assert "normal_stiffness" not in kw
    raw["container"]["base_normal_stiffness"] = "3 GPa/m"
    line = next(ln for ln in inputs.input_text(validate(raw), g, "d.data").splitlines()
                if "peri/unsat/friction" in ln)
    assert line.endswith(" normal_stiffness 3")
    # bonded (the default): the base plate is bonded, no friction fix
    sb = validate({"scene": {"name": "d", "kind": "disc"},
                   "geometry": {"diameter": "12 mm", "points": 300}})
    gb = geo.build(sb)
    assert np.any(gb.types == geo.ANCHOR)
    assert "peri/unsat/friction" not in inputs.input_text(sb, gb, "d.data")
    # the bar: the bed keeps its notches, the soil's bottom layer (dz) slides between them
    sbar = validate(bar(container={"base": "frictional", "base_stiffness": "2 GPa/m",
                                   "base_cohesion": "1 kPa"}))
    gbar = geo.build(sbar)
    text = inputs.input_text(sbar, gbar, "b.data")
    assert np.any(gbar.types == geo.ANCHOR)
    assert "layer 1500 stiffness 2 cohesion 1 friction 0 normal" in text


@pytest.mark.parametrize("container,text", [
    ({"base_cohesion": "5 kPa"},
     "container.base_cohesion: applies where container.base is frictional, not 'bonded'"),
    ({"base": "frictional", "bed": False}, "container.base: a frictional base needs the base"),
    ({"base": "frictional", "base_friction": -1}, "container.base_friction: must be >= 0"),
    ({"base": "frictional", "base_stiffness": "3 kPa"}, "container.base_stiffness: needs a "
     "pressure/length"),
])
def test_frictional_base_rules(container, text):
    with pytest.raises(SceneError, match=text.replace("(", r"\(")):
        validate(bar(container=container))


def test_shipped_scenes_are_valid():
    for name in ("bar", "disc"):
        s = load(REPO / "inputs" / f"{name}.toml")
        assert s.kind == name
    names = sorted(f.stem for f in (REPO / "inputs").glob("*.toml"))
    assert {"bar", "bar_drying", "disc", "disc_40MPa", "disc_drying"} <= set(names)
    for name in names:                                 # every shipped scene loads
        load(REPO / "inputs" / f"{name}.toml")
    dry = load(REPO / "inputs" / "bar_drying.toml")
    assert dry["flow"]["enabled"] and dry.flow_parameters()["step_time"] == pytest.approx(172.8)


def test_bar_geometry_counts_volumes_notches_walls():
    s = load(REPO / "inputs" / "bar.toml").with_params({"container.notch_style": "strip"})
    g = geometry.build(s)
    nx, ny, nz = s["geometry"]["grid"]
    assert g.soil.sum() == nx * ny * nz == 2744
    L, W, T = (s["geometry"][k] for k in ("length", "width", "thickness"))
    assert g.V[g.soil].sum() == pytest.approx(L * W * T, rel=1e-12)
    delta = s["material"]["horizon"]
    # notches: anchor points under the soil, in strips of the notch width at equal spacing
    anchors = g.X[g.types == geometry.ANCHOR]
    n = s["container"]["notches"]
    centres = np.array(g.info["notch_centres"])
    assert np.allclose(np.diff(centres), L / n)
    near = np.abs(anchors[:, 0][:, None] - centres[None, :]).min(1)
    assert np.all(near <= 0.5 * s["container"]["notch_width"] + 1e-12)
    assert np.all(anchors[:, 2] < 0)
    assert len(np.unique(np.abs(anchors[:, 0][:, None] - centres[None, :]).argmin(1))) == n
    # walls at both ends, beyond the soil
    walls = g.X[g.types == geometry.WALL]
    assert (walls[:, 0] < 0).any() and (walls[:, 0] > L).any()
    # container only within one horizon of the soil
    from scipy.spatial import cKDTree
    d, _ = cKDTree(g.X[g.soil]).query(g.X[~g.soil])
    assert d.max() < delta


def test_the_data_file_reads_back_as_written(tmp_path):
    """lammpsio.read_data returns what write_data wrote (units micro), by id."""
    from pydriver import lammpsio
    from pydriver.units import LENGTH, VOLUME
    s = load(REPO / "inputs" / "bar.toml")
    g = geometry.build(s)
    lammpsio.write_data(tmp_path / "b.data", g, s)
    d = lammpsio.read_data(tmp_path / "b.data")
    assert np.array_equal(d["id"], np.arange(1, len(g.X) + 1))
    assert np.array_equal(d["type"], g.types)
    assert np.allclose(d["volume"], g.V * VOLUME, rtol=1e-11)
    assert np.allclose(np.c_[d["x"], d["y"], d["z"]], g.X * LENGTH, rtol=1e-11, atol=1e-6)


@pytest.mark.parametrize("height", [1.0, 0.5])
def test_bar_ridges_replace_the_soil_they_occupy(height):
    """Ridges: the grid cells within half a notch width of each notch centre and
    below notch_height of the thickness become bonded container points (hand
    count: 2 columns x 7 x nz cells per ridge, nz = 2 full height, 1 at half)."""
    s = load(REPO / "inputs" / "bar.toml").with_params(
        {"container.notch_style": "ridge", "container.notch_height": height})
    g = geometry.build(s)
    strip = geometry.build(load(REPO / "inputs" / "bar.toml").with_params(
        {"container.notch_style": "strip"}))
    nz = 2 if height == 1.0 else 1
    ridge = 5 * 2 * 7 * nz
    assert g.soil.sum() == 2744 - ridge
    assert (g.types == geometry.ANCHOR).sum() == (strip.types == geometry.ANCHOR).sum() + ridge
    inside = g.X[(g.types == geometry.ANCHOR) & (g.X[:, 2] > 0)]
    centres = np.array(g.info["notch_centres"])
    assert np.abs(inside[:, 0][:, None] - centres[None, :]).min(1).max() <= 1.5e-3 + 1e-12
    assert inside[:, 2].max() <= height * 3e-3
    T = s["geometry"]["thickness"]
    assert g.info["soil_volume"] == pytest.approx(g.V[g.soil].sum())
    assert g.info["soil_volume"] < 0.295 * 0.012 * T
    with pytest.raises(SceneError, match="notch_height: must be in"):
        s.with_params({"container.notch_height": 1.5})


def test_disc_geometry_volumes_and_container():
    s = validate({"scene": {"name": "d", "kind": "disc", "seed": 5},
                  "geometry": {"diameter": "30 mm", "points": 2500, "radius_min": "0.4 mm"}})
    g = geometry.build(s)
    R, T = 0.015, s["geometry"]["thickness"]
    soil = g.X[g.soil]
    assert abs(g.soil.sum() - 2500) < 0.15 * 2500
    assert np.all(np.hypot(soil[:, 0], soil[:, 1]) < R) and np.all((soil[:, 2] >= 0) & (soil[:, 2] < T))
    assert abs(g.info["voronoi_volume_ratio"] - 1) < 0.01       # Voronoi volumes fill the disc
    assert g.V[g.soil].sum() == pytest.approx(np.pi * R * R * T, rel=1e-12)
    ring = g.X[g.types == geometry.WALL]
    r = np.hypot(ring[:, 0], ring[:, 1])
    assert np.all((r > R) & (r < R + s["material"]["horizon"]))
    base = g.X[g.types == geometry.ANCHOR]
    assert np.all(base[:, 2] < 0)
    # same seed, same points; other seed, other points
    g2 = geometry.build(s)
    assert np.array_equal(g.X, g2.X)
    g3 = geometry.build(s.with_params({"scene.seed": 6}))
    assert not np.array_equal(g.X[g.soil][:10], g3.X[g3.soil][:10])


def test_committed_bar_input_is_generated_from_its_scene(tmp_path):
    """inputs/bar.in and bar.data are what `python -m pydriver write inputs/bar.toml` gives."""
    scene = load(REPO / "inputs" / "bar.toml")
    inputs.write(scene, tmp_path, alt_dir="inputs")
    for name in ("bar.in", "bar.data", "bar.json"):
        assert (tmp_path / name).read_text() == (REPO / "inputs" / name).read_text(), name


@pytest.mark.slow
def test_committed_disc_input_matches_its_scene(tmp_path):
    """The writer reproduces the committed disc.in and disc.json byte for byte
    (written as `python -m pydriver write inputs/disc.toml` does); its points,
    disc.data, are generated (`make data`), not committed, and when present
    must be the writer's."""
    d = tmp_path / "inputs"
    inputs.write(load(REPO / "inputs" / "disc.toml"), d, alt_dir="inputs")
    for f in ("disc.in", "disc.json"):
        assert (d / f).read_bytes() == (REPO / "inputs" / f).read_bytes(), f
    text = (d / "disc.in").read_text()
    assert "suction/ramp 0 4000 200" in text
    rec = json.loads((d / "disc.json").read_text())
    n = int((d / "disc.data").read_text().splitlines()[2].split()[0])
    assert n == sum(rec["counts"].values()) and abs(rec["counts"]["soil"] - 23000) < 0.05 * 23000
    committed = REPO / "inputs" / "disc.data"
    if committed.exists():                      # made by `make data`: not stale
        assert committed.read_bytes() == (d / "disc.data").read_bytes()
    tracked = subprocess.run(["git", "ls-files", "inputs/disc.data"], cwd=REPO,
                             capture_output=True, text=True).stdout
    assert tracked.strip() == ""


def test_writer_models_only_what_the_scene_needs():
    """Contact only where the bed can touch the soil or cracks can open; no bed
    points without contact; container points only within one horizon."""
    base = load(DATA / "tiny_bar.toml")
    g = geometry.build(base)
    assert "contact" in inputs.input_text(base, g, "x.data")
    no_contact = base.with_params({"contact.enabled": False})
    geom_nc = geometry.build(no_contact)
    text = inputs.input_text(no_contact, geom_nc, "x.data")
    assert "contact" not in text.split("pair_style")[1].splitlines()[0]
    # no cracks and no contact-only bed: no contact either
    quiet = base.with_params({"fracture.soil.critical_stretch": 0.0, "fracture.wall.critical_stretch": 0.0,
                              "container.bed": False})
    gq = geometry.build(quiet)
    tq = inputs.input_text(quiet, gq, "x.data")
    assert "contact" not in tq.split("pair_style")[1].splitlines()[0]
    assert "peri/unsat/fracture" not in tq
    # uniform suction: the only fixes are the restraint, the ramp and the fracture (no flow)
    for t in (text, tq):
        styles = {ln.split()[3] for ln in t.splitlines() if ln.startswith("fix ")}
        assert styles <= {"setforce", "suction/ramp", "peri/unsat/fracture"}, styles
        assert "suction/ramp" in styles


def test_dynamic_solver_fields_reach_the_relax_command():
    """check, mass, safety and damp reach peri/unsat/relax where a scene sets
    them apart from their defaults (the plugin's own: test_dynamics.py), and a
    safety or damp outside (0, 1] or outside mode dynamic is refused."""
    base = load(DATA / "tiny_bar.toml").with_params({"solver.mode": "dynamic"})

    def relax_line(scene):
        text = inputs.input_text(scene, geometry.build(scene), "x.data")
        return next(ln for ln in text.splitlines() if ln.startswith("peri/unsat/relax"))

    line = relax_line(base)
    assert "mode dynamic" in line and not any(k in line.split()
                                              for k in ("check", "mass", "safety", "damp"))
    line = relax_line(base.with_params({"solver.safety": 0.99, "solver.mass": "block",
                                        "solver.check": 5, "solver.damp": 0.5}))
    assert (" check 5 " in line and " mass block " in line and " safety 0.99" in line
            and " damp 0.5" in line), line
    with pytest.raises(SceneError, match=r"solver.safety.*in \(0, 1\]"):
        base.with_params({"solver.safety": 1.5})
    with pytest.raises(SceneError, match="solver.safety: applies where solver.mode is dynamic"):
        base.with_params({"solver.mode": "staggered", "solver.safety": 0.99})
    with pytest.raises(SceneError, match=r"solver.damp.*in \(0, 1\]"):
        base.with_params({"solver.damp": 0.0})
    with pytest.raises(SceneError, match="solver.damp: applies where solver.mode is dynamic"):
        base.with_params({"solver.mode": "staggered", "solver.damp": 0.5})


def test_sweep_values_parse_numbers_words_and_bracketed_lists():
    from pydriver import sweep
    assert sweep.parse_values("0.002,3 mm", "material.horizon") == [0.002, "3 mm"]
    assert sweep.parse_values("3,4", "loading.steps") == [3, 4]
    assert sweep.parse_values("true", "container.bed") == [True]
    assert sweep.parse_values("ridge", "container.notch_style") == ["ridge"]
    assert sweep.parse_values("007", "scene.name") == ["007"]          # a string stays one
    assert sweep.parse_values("[10;20],[30]", "output.map_steps") == [[10, 20], [30]]
    assert sweep.parse_values("2e-4", "fracture.soil.critical_stretch") == [2e-4]
    for text, field, words in (("3.5", "loading.steps", "expected an integer"),
                               ("yes", "container.bed", "expected true or false"),
                               ("10", "output.map_steps", "a list"),
                               ("1", "fracture.soil", "is a table of fields"),
                               ("1", "fracture.nope", "unknown field")):
        with pytest.raises(SceneError, match=words):
            sweep.parse_values(text, field)


def test_doc_field_table_is_the_schema():
    """doc/scenes.md holds the table generated from the declarations, verbatim."""
    from pydriver import schema
    text = (REPO / "doc" / "scenes.md").read_text()
    assert schema.table() in text
    p = subprocess.run([sys.executable, "-m", "pydriver", "fields"], capture_output=True,
                       text=True, cwd=REPO)
    assert p.returncode == 0 and p.stdout == schema.table()


def test_every_declared_rule_runs_and_its_text_is_the_message():
    """Each grammar rule of the schema is evaluated on the default scenes and
    a value breaking it gets the rule's own text back."""
    from pydriver import schema
    for kind in schema.KINDS:
        sc = validate({"scene": {"name": "x", "kind": kind}})
        for path, f in schema.fields(kind):
            if f.kind not in ("float", "int") or f.check is not None or not f.rule:
                continue
            ok, _ = schema.rule_holds(f.rule, _value(sc, path), path.split(".")[0], sc)
            assert ok, (kind, path, f.rule)
    with pytest.raises(SceneError, match=r"loading.steps: must be in 1\.\.1000000, got 0"):
        validate(bar(loading={"steps": 0}))
    with pytest.raises(SceneError, match=r"must be in \[vg_s1, 1\] \(vg_s1 = 0.5\), got 0.4"):
        validate(bar(material={"vg_s1": 0.5, "vg_s2": 0.4}))
    with pytest.raises(SceneError, match=r"solver.ftol_pass: must be >= ftol, or 0 \(ftol = "):
        validate(bar(solver={"ftol_pass": 1e-8}))
    assert validate(bar(solver={"ftol_pass": 0.0}))["solver"]["ftol_pass"] == 0.0


def _value(sc, path):
    section, *keys = path.split(".")
    v = sc[section]
    for k in keys:
        v = v[k]
    return v


def test_per_pair_fracture_fields_reach_their_pair_of_the_fix():
    """Each per-pair table ([fracture.soil], [fracture.adhesion], [fracture.wall])
    writes its own `pair I J` keywords; the scatter of any pair adds the seed."""
    from pydriver import geometry as geo
    sc = validate(bar(scene={"name": "b", "kind": "bar", "seed": 5}, fracture={
        "soil": {"energy": 0.0, "critical_stretch": 2e-4, "scatter": "normal",
                 "scatter_value": 0.1},
        "adhesion": {"critical_stretch": 1e-4, "scatter": "weibull", "scatter_value": 6},
        "wall": {"energy": "0.5 J/m^2", "critical_stretch": 0.0}}))
    line = next(ln for ln in inputs.input_text(sc, geo.build(sc), "b.data").splitlines()
                if "peri/unsat/fracture" in ln)
    assert " seed 5 " in line
    assert "pair 1 1 energy off stretch 0.0002 scatter normal 0.1 pair" in line
    assert "pair 1 3 energy off stretch 0.0001 scatter weibull 6 pair" in line
    assert "pair 1 4 energy 500 stretch off pair 2*4 2*4 energy off stretch off" in line
    plain = validate(bar())
    line = next(ln for ln in inputs.input_text(plain, geo.build(plain), "b.data").splitlines()
                if "peri/unsat/fracture" in ln)
    assert "seed" not in line and "scatter" not in line
    with pytest.raises(SceneError, match=r"fracture.adhesion.scatter_value: must be a Weibull "
                       r"modulus >= 1, or a normal CoV in \(0, 0.3\] \(scatter = weibull\), "
                       r"got 0.5"):
        validate(bar(fracture={"adhesion": {"scatter": "weibull", "scatter_value": 0.5}}))
    with pytest.raises(SceneError, match="fracture.scatter: renamed fracture.soil.scatter"):
        validate(bar(fracture={"scatter": "normal"}))


def test_benchmark_overrides_take_one_typed_value_per_field():
    """`-p FIELD=V` of a benchmark: one value per field, typed by the field's
    declaration; two values, a missing value or a field given twice are
    refused by name."""
    from pydriver.sweep import parse_overrides
    assert parse_overrides(["solver.ftol=1e-6", "loading.steps=3"]) == {
        "solver.ftol": 1e-6, "loading.steps": 3}
    for items, msg in ((["solver.ftol=1e-6,1e-5"], "one value here, not 2"),
                       (["solver.ftol"], "expected FIELD=V1,V2"),
                       (["loading.steps=2", "loading.steps=3"], "given twice")):
        with pytest.raises(SceneError, match=msg):
            parse_overrides(items)
