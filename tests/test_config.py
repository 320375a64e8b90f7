"""Scene loading and validation: every rule rejects bad input with the key path, value and rule."""
import subprocess
import sys

import numpy as np
import pytest

from taichi_fsi.config import SceneError, apply_overrides, build_scene, load_raw, load_scene, scene_keys_markdown
from taichi_fsi.config import lattice_count
from taichi_fsi.geometry import fill_box, fluid_layout, solid_layout, wall_layout
from taichi_fsi.config import Box

from conftest import ROOT, SCENES

PLATE = SCENES / "oscillating_plate.yaml"


def _err(overrides, path=PLATE):
    with pytest.raises(SceneError) as e:
        load_scene(path, overrides)
    return str(e.value)


def test_plate_scene_loads_with_typed_values():
    cfg, _ = load_scene(PLATE)
    assert cfg.dx == 0.002 and abs(cfg.h - 0.0024) < 1e-15
    m = cfg.solids["plate"].material
    assert m.K == 3.25e6 and abs(m.E - 3 * 3.25e6 * (1 - 2 * 0.3975)) < 1e-6
    assert cfg.solids["plate"].initial_velocity.kind == "cantilever_mode"
    assert not cfg.has_fluid and cfg.has_solid


def test_set_parses_values_as_yaml():
    cfg, _ = load_scene(PLATE, ["resolution.dx=0.004", "solids.plate.shape.box.max=[0.25,0.01]"])
    assert cfg.dx == 0.004
    assert cfg.solids["plate"].shape.box.max == (0.25, 0.01)


@pytest.mark.parametrize("override, words", [
    ("solids.plate.materail.density=3", ["solids.plate.materail", "did you mean 'material'"]),
    ("solids.plate.material.density=-3", ["solids.plate.material.density", "-3", "> 0"]),
    ("resolution.dx=0", ["resolution.dx", "> 0"]),
    ("resolution.dx=abc", ["resolution.dx", "number"]),
    ("solids.plate.material.poisson=0.5", ["poisson", "(-1, 0.5)"]),
    ("solids.plate.material.bulk_modulus=-1", ["bulk_modulus", "> 0"]),
    ("time.end=0", ["time.end", "> 0"]),
    ("time.cfl=1.5", ["time.cfl", "(0, 1]"]),
    ("time.cfl=0", ["time.cfl", "(0, 1]"]),
    ("probes.tip.body=plat", ["probes.tip.body", "plat", "names no solid"]),
    ("probes.gauge={kind: water_level, at: [0.1, 0.0]}", ["probes.gauge", "water_level", "needs a fluid block"]),
    ("probes.gauge={kind: water_level}", ["probes.gauge.at", "required"]),
    ("probes.load={kind: fluid_force}", ["probes.load.body", "required"]),
    ("probes.load={kind: fluid_force, body: plate}", ["probes.load", "fluid_force", "needs a fluid block"]),
    ("solids.plate.shape.box.max=[0.35,0.01]", ["solids.plate", "outside the domain"]),
    ("gravity=[0, 1, 2]", ["gravity", "2 numbers"]),
    ("output.field=colour", ["output.field", "one of"]),
    ("shifting.wall_guard=3", ["shifting.wall_guard = 3", "kernel support"]),
])
def test_bad_values_are_rejected_with_key_value_and_rule(override, words):
    msg = _err([override])
    for w in words:
        assert w in msg, (w, msg)


GATE = SCENES / "dam_break_elastic_gate.yaml"


@pytest.mark.parametrize("override", [
    "fluid_solver.kernel_correction=true", "fluid_solver.pcg.warm_start=true",
    "fluid_solver.free_surface.ghost_extension=true", "fluid_solver.dry_boundary=dirichlet",
    "fluid_solver.gradient_kappa=1.0",
    "solids.gate.mass=shape", "probes.gate_tip.extrapolate=true", "solid_solver.kernel_correction=true",
    "fluid_solver.free_surface.blend=row",
    "fluid_solver.pressure_gradient=corrected_difference", "fluid_solver.wall_pressure=adami_strict",
    "shifting.dry_walls=air",
])
def test_a_removed_key_is_an_unknown_key_naming_it(override):
    key = override.split("=")[0]
    msg = _err([override], GATE)
    assert msg.startswith(f"{key}: unknown key"), msg


@pytest.mark.parametrize("override", [
    "coupling.ppe_solid=prescribed", "coupling.relaxation=0.1", "coupling.pressure_load=eq47",
    "coupling.load_neighbours=fluid",
])
def test_a_key_of_the_removed_coupling_section_is_an_unknown_key_naming_the_section(override):
    msg = _err([override], GATE)
    assert msg.startswith("coupling: unknown key"), msg


@pytest.mark.parametrize("override", [
    "fluid_solver.pcg.preconditioner=none",
])
def test_a_removed_choice_is_rejected_with_the_ones_that_stay(override):
    key, value = override.split("=")
    msg = _err([override], GATE)
    assert msg.startswith(f"{key} = '{value}': must be one of"), msg


def test_the_preconditioner_defaults_to_two_level_and_jacobi_stays_a_choice():
    assert load_scene(GATE)[0].fluid_solver.pcg.preconditioner == "two_level"
    assert load_scene(GATE, ["fluid_solver.pcg.preconditioner=jacobi"])[0].fluid_solver.pcg.preconditioner == "jacobi"
    row = next(l for l in scene_keys_markdown().splitlines() if l.startswith("| `fluid_solver.gradient.symmetric_below`"))
    assert row.split("|")[4].strip() == ""  # no unit


def test_young_and_bulk_modulus_together_is_an_error():
    assert "exactly one of youngs_modulus, bulk_modulus" in _err(["solids.plate.material.youngs_modulus=1e6"])


def test_overlapping_bodies_are_rejected_but_a_clamp_may_sit_in_a_wall():
    raw = load_raw(PLATE)
    bad = apply_overrides(raw, {"solids.blob": {"shape": {"box": {"min": [0.1, 0.0], "max": [0.15, 0.05]}},
                                                "material": {"density": 1000, "poisson": 0.3, "youngs_modulus": 1e6}}})
    with pytest.raises(SceneError, match="overlaps"):
        build_scene(bad)
    ok = apply_overrides(raw, {"walls.holder": {"shape": {"box": {"min": [-0.02, -0.02], "max": [0.0, 0.02]}}}})
    cfg = build_scene(ok)
    walls, solid = wall_layout(cfg), solid_layout(cfg)
    # the wall's particles inside the clamp gave way to the clamp's: no two particles coincide
    import numpy as np
    d = np.linalg.norm(walls.x[:, None] - solid.x[None], axis=-1)
    assert d.min() > 0.49 * cfg.dx
    assert walls.n == 10 * 20 - 4 * 10


def test_a_jittered_start_keeps_each_particle_in_its_cell_and_repeats_with_its_seed():
    tank = SCENES / "hydrostatic.yaml"
    x0 = fluid_layout(load_scene(tank)[0]).x
    j = [fluid_layout(load_scene(tank, ["fluids.water.jitter=0.2", f"fluids.water.jitter_seed={s}"])[0]).x
         for s in (0, 0, 1)]
    dx = 0.01
    d = (j[0] - x0) / dx
    assert np.abs(d).max() <= 0.2 and np.abs(d).max() > 0.19  # uniform in [-0.2, 0.2] dx
    assert abs(d.mean()) < 0.01 and abs(d.std() - 0.2 / np.sqrt(3)) < 0.01
    assert np.array_equal(j[0], j[1]) and not np.allclose(j[0], j[2])
    assert "jitter" in _err(["fluids.water.jitter=0.5"], tank) and "[0, 0.5)" in _err(["fluids.water.jitter=0.5"], tank)


def test_lattice_fills_box_at_half_offsets():
    assert lattice_count(0.2, 0.002) == 100 and lattice_count(0.005, 0.002) == 2
    x = fill_box(Box(min=(0.0, -0.01), max=(0.2, 0.01)), 0.002)
    assert x.shape == (1000, 2)
    assert abs(x[:, 0].min() - 0.001) < 1e-12 and abs(x[:, 1].max() - 0.009) < 1e-12


def test_scene_keys_doc_is_up_to_date():
    assert (ROOT / "docs" / "scene_keys.md").read_text() == scene_keys_markdown(), \
        "regenerate: python -m taichi_fsi.config > docs/scene_keys.md"


def test_every_scene_file_validates():
    scenes = sorted(SCENES.glob("*.yaml"))
    assert scenes
    for s in scenes:
        load_scene(s)


@pytest.mark.parametrize("override, key", [("solids.plate.materail.density=3", "solids.plate.materail"),
                                           ("solids.plate.material.density=-1", "solids.plate.material.density"),
                                           ("probes.tip.body=nothing", "probes.tip.body")])
def test_cli_run_with_a_bad_scene_exits_nonzero_with_one_line_and_simulates_nothing(tmp_path, override, key):
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "taichi_fsi", "run", str(PLATE), "--set", override,
                        "--out", str(out), "--quiet"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    lines = [l for l in r.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and key in lines[0], r.stderr
    assert not out.exists()


@pytest.mark.parametrize("dx", [0.004, 0.0024])
def test_a_clamp_off_the_wall_lattice_leaves_no_hole_in_the_floor(dx):
    """The baffle is clamped in the tank floor with faces (0.286, 0.298) off the floor's lattice: the
    floor's top layer, wall and clamp particles together, must have no gap a fluid particle fits
    through (before the fix the wall gave way 0.49 dx around the clamp box: a 1.5-1.8 dx gap beside
    it, and a water particle left the tank there)."""
    import numpy as np
    cfg = load_scene(SCENES / "elastic_baffle.yaml", overrides=[f"resolution.dx={dx}"])[0]
    pts = np.concatenate([wall_layout(cfg).x, solid_layout(cfg).x])
    xs = np.linspace(0.25, 0.33, 801)
    probe = np.stack([xs, np.full_like(xs, -0.5 * dx)], axis=1)  # the floor's top row
    gap = np.linalg.norm(probe[:, None] - pts[None], axis=-1).min(axis=1).max()
    assert gap < 0.65 * dx  # a regular row: 0.5 dx between two particles
