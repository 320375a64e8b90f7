"""Bodies a user builds: clamps of any shape or of several pieces, their mirror condition, water filled
around walls and solids, one fluid density, and the live gravity reaching the receding-wall rule."""
import math
import subprocess
import sys

import numpy as np
import pytest
import yaml

from taichi_fsi.config import SceneError, build_scene, load_raw
from taichi_fsi.geometry import CARVE_FRACTION, carve_reach, fill_shape, fluid_layout, solid_layout, wall_layout
from taichi_fsi.simulation import Simulation
from taichi_fsi.solid import mirror_partners

from conftest import SCENES

L, T = 0.2, 0.01  # the plate held at both ends: length between the clamp faces, thickness


def _plate(dx, clamp=None, cond="fixed", E=1.0e7, nu=0.3, rho=1000.0, end=0.12, damping=None):
    """A plate of L x T lying along x, by default held by a fixed clamp 3 spacings deep at each end, under
    gravity, damped at 1.4 times its first clamped-clamped angular frequency so that it settles."""
    c = 3 * dx
    if clamp is None:
        clamp = {"pieces": [{"box": {"min": [-c, -T / 2], "max": [0.0, T / 2]}},
                            {"box": {"min": [L, -T / 2], "max": [L + c, T / 2]}}]}
    D = E * T ** 3 / (12 * (1 - nu ** 2))
    w1 = (4.730 / L) ** 2 * math.sqrt(D / (rho * T))
    return build_scene({
        "name": "plate", "domain": {"min": [-0.02, -0.05], "max": [L + 0.02, 0.05]},
        "resolution": {"dx": dx}, "time": {"end": end}, "gravity": [0.0, -9.81],
        "solids": {"plate": {"shape": {"box": {"min": [0.0, -T / 2], "max": [L, T / 2]}}, "clamp": clamp,
                             "clamp_condition": cond, "damping": 1.4 * w1 if damping is None else damping,
                             "material": {"density": rho, "youngs_modulus": E, "poisson": nu}}},
        "probes": {"mid": {"kind": "solid_point", "body": "plate", "at": [L / 2, 0.0]}},
        "output": {"every": end / 10, "frames": False, "video": False},
        "stability": {"energy_growth": 1.0e9}})  # gravity does work on the settling plate: no energy budget


def _clamped_clamped(E=1.0e7, nu=0.3, rho=1000.0, g=9.81):
    """Mid-span static deflection of the clamped-clamped plate under its own weight q = rho g T (plane
    strain): bending q L^4 / (384 D), D = E T^3 / (12 (1 - nu^2)), and the Timoshenko shear term
    q L^2 / (8 kappa G T), kappa = 5/6 (the shear force q x of each half-span over kappa G T, integrated)."""
    D = E * T ** 3 / (12 * (1 - nu ** 2))
    q = rho * g * T
    return q * L ** 4 / (384 * D), q * L ** 2 / (8 * (5 / 6) * E / (2 * (1 + nu)) * T)


# ---- clamps of any shape, of several pieces ------------------------------------------------------
def test_a_plate_held_at_both_ends_gets_a_clamp_at_each_end_one_spacing_from_its_body():
    dx = 0.0025
    lay = solid_layout(_plate(dx))
    x, cl = lay.x, lay.extra["clamped"] == 1
    left, right = cl & (x[:, 0] < 0), cl & (x[:, 0] > L)
    assert left.sum() == right.sum() == 3 * 4 and left.sum() + right.sum() == cl.sum()
    assert abs(x[~cl, 0].min() - x[left, 0].max() - dx) < 1e-9 and abs(x[right, 0].min() - x[~cl, 0].max() - dx) < 1e-9
    assert len(np.unique(np.round(x / (0.5 * dx)), axis=0)) == len(x)  # no particle twice


def test_one_piece_is_the_clamp_of_that_shape_and_overlapping_pieces_share_their_points():
    dx = 0.0025
    box = {"box": {"min": [-3 * dx, -T / 2], "max": [0.0, T / 2]}}
    one, listed = solid_layout(_plate(dx, clamp=box)), solid_layout(_plate(dx, clamp={"pieces": [box]}))
    assert np.array_equal(one.x, listed.x) and np.array_equal(one.extra["clamped"], listed.extra["clamped"])
    twice = solid_layout(_plate(dx, clamp={"pieces": [box, box]}))
    assert np.array_equal(twice.x, one.x)


def test_a_bare_list_of_shapes_is_a_clamp_of_those_pieces():
    """`clamp: [shape, shape]` is `clamp: {pieces: [shape, shape]}`: the same clamp, the same particles held at
    both ends (the plate's 2 x 12), and a bad piece or an empty list is the same scene error."""
    dx = 0.0025
    pieces = [{"box": {"min": [-3 * dx, -T / 2], "max": [0.0, T / 2]}}, {"box": {"min": [L, -T / 2], "max": [L + 3 * dx, T / 2]}}]
    bare, mapped = _plate(dx, clamp=pieces), _plate(dx, clamp={"pieces": pieces})
    assert bare.solids["plate"].clamp == mapped.solids["plate"].clamp
    lay = solid_layout(bare)
    assert np.array_equal(lay.x, solid_layout(mapped).x) and lay.extra["clamped"].sum() == 2 * 12
    msg = _scene_error(_plate, dx, clamp=[pieces[0], {"box_outline": {"min": [-0.01, -0.01], "max": [0.0, 0.01]}}])
    assert "solids.plate.clamp.pieces[1].box_outline" in msg
    assert "solids.plate.clamp.pieces = []" in _scene_error(_plate, dx, clamp=[])


def test_a_circle_and_a_polygon_clamp_are_filled_on_the_bodys_lattice_and_hold_the_body_inside_them():
    dx = 0.0025
    circle = {"circle": {"center": [0.0, 0.0], "radius": 0.01}}  # half in the body: those particles are held
    lay = solid_layout(_plate(dx, clamp=circle))
    x, cl = lay.x, lay.extra["clamped"] == 1
    r = np.hypot(x[:, 0], x[:, 1])
    assert np.all(r[cl] < 0.01) and np.all(r[~cl] >= 0.01)
    on_lattice = (x - np.array([0.0, -T / 2])) / dx - 0.5
    assert np.allclose(on_lattice, np.round(on_lattice), atol=1e-9)  # the body's lattice, continued
    assert cl[x[:, 0] > 0].sum() > 0  # the body's own particles inside the disc
    tri = {"polygon": {"points": [[0.0, -T / 2], [-0.01, -0.015], [-0.01, 0.015], [0.0, T / 2]]}}
    lay = solid_layout(_plate(dx, clamp=tri))
    cl = lay.extra["clamped"] == 1
    assert cl.sum() > 0 and np.all(lay.x[cl, 0] < 0) and np.all(lay.x[~cl, 0] > 0)


MATERIAL = {"density": 1000, "youngs_modulus": 1e7, "poisson": 0.3}


def _plate_at_a_wall(dx, clamp):
    """The plate (no damping, no probes) with a wall block 4 cm deep at its left end, x < 0."""
    return {"name": "w", "domain": {"min": [-0.05, -0.05], "max": [0.25, 0.05]}, "resolution": {"dx": dx},
            "time": {"end": 0.01}, "walls": {"block": {"shape": {"box": {"min": [-0.04, -0.03], "max": [0.0, 0.03]}}}},
            "solids": {"plate": {"shape": {"box": {"min": [0.0, -T / 2], "max": [L, T / 2]}}, "clamp": clamp,
                                 "material": MATERIAL}}}


def test_a_wall_gives_way_to_a_circle_clamp_a_quarter_spacing_inside_it():
    dx = 0.0025
    cfg = build_scene(_plate_at_a_wall(dx, {"circle": {"center": [-0.01, 0.0], "radius": 0.01}}))
    w = wall_layout(cfg).x
    d = np.hypot(w[:, 0] + 0.01, w[:, 1])
    assert np.all(d >= 0.01 - 0.25 * dx) and np.any(d < 0.01 + 0.5 * dx)  # gave way inside, kept the rest


@pytest.mark.parametrize("dx", [0.0025, 0.00125])
def test_each_piece_of_a_mirror_clamp_mirrors_the_body_across_its_own_face(dx):
    cfg = _plate(dx, cond="mirror")
    lay = solid_layout(cfg)
    cl = lay.extra["clamped"] == 1
    ghost_of, mirror_of = mirror_partners(cfg, lay.x, lay.block, lay.extra["clamped"])
    assert np.all(ghost_of[cl] >= 0) and np.all(ghost_of[~cl] == -1)
    ghost, body = lay.x[cl], lay.x[ghost_of[cl]]
    face = np.where(ghost[:, 0] < 0, 0.0, L)  # the lattice faces are the box faces here
    assert np.allclose(ghost[:, 1], body[:, 1]) and np.allclose(ghost[:, 0] - face, face - body[:, 0])
    assert np.all(mirror_of[ghost_of[cl]] == np.nonzero(cl)[0])


def _scene_error(cfg_fn, *args, **kw):
    with pytest.raises(SceneError) as e:
        cfg_fn(*args, **kw)
    return str(e.value)


def test_a_mirror_clamp_piece_that_lies_against_no_face_or_is_wider_than_the_body_is_a_scene_error():
    dx = 0.0025
    left = {"box": {"min": [-3 * dx, -T / 2], "max": [0.0, T / 2]}}
    corner = {"box": {"min": [L, T / 2], "max": [L + 3 * dx, T / 2 + 3 * dx]}}  # beyond two faces at once
    msg = _scene_error(_plate, dx, clamp={"pieces": [left, corner]}, cond="mirror")
    assert "solids.plate.clamp_condition = 'mirror'" in msg and "solids.plate.clamp.pieces[1]" in msg
    assert "no one face" in msg
    wide = {"box": {"min": [L, -T], "max": [L + 3 * dx, T]}}  # twice the plate's thickness
    msg = _scene_error(_plate, dx, clamp={"pieces": [left, wide]}, cond="mirror")
    assert "pieces[1]" in msg and "no body particle at its image" in msg
    disc = {"circle": {"center": [0.0, 0.0], "radius": 0.01}}  # overlaps the body: no face to mirror across
    msg = _scene_error(_plate, dx, clamp=disc, cond="mirror")
    assert "solids.plate.clamp (circle" in msg
    _plate(dx, clamp={"pieces": [left, corner]}, cond="fixed")  # fixed holds any clamp
    _plate(dx, clamp=disc, cond="fixed")


def test_a_clamp_piece_without_a_lattice_point_or_of_no_clamp_kind_is_a_scene_error():
    dx = 0.0025
    tiny = {"circle": {"center": [-0.0001, 0.0051], "radius": 0.0002}}
    msg = _scene_error(_plate, dx, clamp={"pieces": [{"box": {"min": [-3 * dx, -T / 2], "max": [0.0, T / 2]}}, tiny]})
    assert "solids.plate.clamp.pieces[1].circle" in msg and "no point of the body's lattice" in msg
    msg = _scene_error(_plate, dx, clamp={"pieces": [{"box_outline": {"min": [-0.01, -0.01], "max": [0.0, 0.01]}}]})
    assert "solids.plate.clamp.pieces[0].box_outline" in msg
    msg = _scene_error(_plate, dx, clamp={"pieces": []})
    assert "solids.plate.clamp.pieces" in msg


def test_cli_check_exits_2_naming_the_mirror_clamp_that_cannot_apply(tmp_path):
    raw = load_raw(SCENES / "dam_break_elastic_gate.yaml")
    raw["solids"]["gate"]["clamp_condition"] = "mirror"
    b = raw["solids"]["gate"]["clamp"]["box"]
    b["max"] = [b["max"][0] + 0.002, b["max"][1]]  # wider than the gate: its edge particles have no image
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(raw))
    r = subprocess.run([sys.executable, "-m", "taichi_fsi", "check", str(path)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "solids.gate.clamp_condition = 'mirror'" in r.stderr and "no body particle at its image" in r.stderr


@pytest.mark.parametrize("cond, dxs, bounds", [("fixed", (0.0025, 0.00125), (0.22, 0.09)),
                                               ("mirror", (0.00125,), (0.03,))])
def test_a_plate_clamped_at_both_ends_settles_at_the_clamped_clamped_deflection(cond, dxs, bounds):
    """Mid-span static deflection of the 200 x 10 mm plate (E 10 MPa, nu 0.3, 1000 kg/m^3) under its own
    weight against w = q L^4 / (384 D) plus the Timoshenko shear term (+3.4 % here, 8 T^2 / ((1 - nu)
    kappa L^2) of the bending term), w/T = 0.046 (linear). The fixed clamp acts some 1.5-1.7 spacings
    inside each clamp box, so the plate bends as a longer one: measured +18.6 % at 4 particles through
    the thickness (dx = 2.5 mm), +6.6 % at 8, +3.2 % at 16 (0.625 mm, not run here); the mirror clamp
    +7.7 % at 4 and +1.6 % at 8. The bounds (22 %, 9 %, 3 %) leave 1.4-3.4 points over each measured error
    for the settling (the last tenth of the run moves under 1 %) and for changes of the solid solver; the
    fixed error must also fall at least by half from 4 to 8 particles (the clamp offset, a fixed number of
    spacings, is first order in dx)."""
    wb, ws = _clamped_clamped()
    errs = []
    for dx, bound in zip(dxs, bounds):
        sim = Simulation(_plate(dx, cond=cond), render=False)
        sim.run()
        uy = np.asarray(sim.probes()["mid_uy"])
        tail = uy[int(0.9 * len(uy)):]
        assert np.ptp(tail) < 0.01 * abs(tail.mean())  # settled
        err = -tail.mean() / (wb + ws) - 1
        assert 0 < err < bound, (dx, err)  # the SPH plate is softer than the theory's, never stiffer
        errs.append(err)
    if len(errs) == 2:
        assert errs[1] < 0.5 * errs[0], errs


# ---- water around bodies -------------------------------------------------------------------------
def _tank(dx=0.01, solid_dx=0.005, body=None, wall_block=None):
    """A 1 m x 0.6 m water column in a tank, with a body in it (a solid, a wall block or both)."""
    raw = {"name": "tank", "domain": {"min": [-0.1, -0.1], "max": [1.1, 0.8]},
           "resolution": {"dx": dx, "solid_dx": solid_dx}, "time": {"end": 0.01},
           "fluids": {"water": {"shape": {"box": {"min": [0.0, 0.0], "max": [1.0, 0.6]}}}},
           "walls": {"tank": {"shape": {"box_outline": {"min": [0.0, 0.0], "max": [1.0, 0.75]}}, "open_top": True}}}
    if wall_block is not None:
        raw["walls"]["block"] = {"shape": wall_block}
    if body is not None:
        raw["solids"] = {"body": {"shape": body, "material": {"density": 500, "youngs_modulus": 1e6, "poisson": 0.3}}}
    return build_scene(raw)


CYLINDER = {"circle": {"center": [0.3, 0.3], "radius": 0.1}}  # under water, clear of the floor
BLOCK = {"box": {"min": [0.6, 0.1], "max": [0.8, 0.25]}}  # a wall block clear of the floor


@pytest.mark.parametrize("dx, solid_dx", [(0.01, 0.005), (0.01, 0.01), (0.0137, 0.0061)])
def test_water_is_filled_around_a_submerged_cylinder_and_a_block_clear_of_the_floor(dx, solid_dx):
    cfg = _tank(dx, solid_dx, body=CYLINDER, wall_block=BLOCK)
    fl = fluid_layout(cfg).x
    pts, reach = carve_reach(cfg)
    d = np.linalg.norm(fl[:, None, :] - pts[None, :, :], axis=-1)
    # the rule: no fluid particle nearer a wall or solid particle than its reach, CARVE_FRACTION of the
    # mean spacing; and every lattice point beyond every reach is kept
    assert np.all(d >= reach[None, :])
    lattice = fill_shape(cfg.fluids["water"].shape, dx)
    dl = np.linalg.norm(lattice[:, None, :] - pts[None, :, :], axis=-1)
    assert len(fl) == int(np.all(dl >= reach[None, :], axis=1).sum())
    assert np.allclose(reach[:wall_layout(cfg).n], CARVE_FRACTION * dx)
    # the volume: the column less the bodies, within the carving's band along the bodies' outlines (the
    # first row keeps 0 to 1 spacing off the surface, 0.25-0.31 dx on average from the rule)
    column = 1.0 * 0.6 - math.pi * 0.1 ** 2 - 0.2 * 0.15
    outline = 2 * math.pi * 0.1 + 2 * (0.2 + 0.15)
    water = len(fl) * dx * dx
    assert abs(water - column) < 0.5 * dx * outline, (water, column)
    assert water < column  # the band is a gap, never an overlap


def test_a_fluid_shape_may_overlap_walls_and_solids_but_not_another_fluid():
    cfg = _tank(body=CYLINDER, wall_block=BLOCK)
    assert fluid_layout(cfg).n > 0
    raw = {"name": "two", "domain": {"min": [-0.1, -0.1], "max": [1.1, 0.8]}, "resolution": {"dx": 0.01},
           "time": {"end": 0.01},
           "fluids": {"a": {"shape": {"box": {"min": [0.0, 0.0], "max": [0.6, 0.6]}}},
                      "b": {"shape": {"box": {"min": [0.4, 0.0], "max": [1.0, 0.6]}}}}}
    with pytest.raises(SceneError, match="fluids.a overlaps fluids.b"):
        build_scene(raw)


@pytest.mark.parametrize("kind", ["wall", "solid"])
def test_still_water_around_a_cylinder_stays_still_and_out_of_it(kind):
    """Ten steps of still water carved around a submerged cylinder, a rigid wall one or an elastic one of
    water's density on the water's lattice: no fluid particle enters it, and the water barely moves at
    the start (no crowding kick at the carved outline): measured 0.016 m/s (0.7 % of sqrt(g H)) for both,
    as in the tank without a cylinder (0.012 m/s). An elastic cylinder at solid_dx = dx / 2 kicks the water
    to 0.30 m/s in the same ten steps, a lattice-aligned elastic box at dx / 2 to 0.06-0.07 m/s: the finer
    solid's coupling, not the carving (at 0.6, 0.75 or 0.9 of the mean spacing the same)."""
    cyl = {"circle": {"center": [0.5, 0.3], "radius": 0.1}}
    cfg = _tank(dx=0.02, solid_dx=0.02, **({"wall_block": cyl} if kind == "wall" else {"body": cyl}))
    if kind == "solid":
        cfg = build_scene({**load_raw_dict(cfg), "solids": {"body": {
            "shape": cyl, "material": {"density": 1000, "youngs_modulus": 1e6, "poisson": 0.3}}}})
    sim = Simulation(cfg, render=False)
    for _ in range(10):
        sim.step()
    snap = sim.particles()
    x, v = snap["fluid"]["x"], snap["fluid"]["v"]
    assert np.hypot(x[:, 0] - 0.5, x[:, 1] - 0.3).min() > 0.1
    assert np.abs(v).max() < 0.02 * math.sqrt(9.81 * 0.6), np.abs(v).max()


def load_raw_dict(cfg):
    from taichi_fsi.config import resolved_dict
    return resolved_dict(cfg)


# ---- one fluid density ---------------------------------------------------------------------------
def _two_densities_raw():
    return {"name": "two", "domain": {"min": [-0.1, -0.1], "max": [1.1, 0.8]}, "resolution": {"dx": 0.02},
            "time": {"end": 0.01},
            "fluids": {"fresh": {"shape": {"box": {"min": [0.0, 0.0], "max": [0.5, 0.4]}}},
                       "brine": {"shape": {"box": {"min": [0.5, 0.0], "max": [1.0, 0.4]}}, "density": 1025}},
            "walls": {"tank": {"shape": {"box_outline": {"min": [0.0, 0.0], "max": [1.0, 0.75]}}, "open_top": True}}}


def test_a_second_fluid_density_is_a_scene_error_naming_the_key():
    with pytest.raises(SceneError) as e:
        build_scene(_two_densities_raw())
    msg = str(e.value)
    assert "fluids.brine.density = 1025" in msg and "fluids.fresh.density = 1000" in msg
    raw = _two_densities_raw()
    raw["fluids"]["brine"]["density"] = 1000.0
    build_scene(raw)  # one density: fine


@pytest.mark.parametrize("command", ["check", "run"])
def test_cli_check_and_run_exit_2_on_a_second_fluid_density(tmp_path, command):
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(_two_densities_raw()))
    args = [sys.executable, "-m", "taichi_fsi", command, str(path)]
    if command == "run":
        args += ["--out", str(tmp_path / "run"), "--quiet"]
    r = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "fluids.brine.density" in r.stderr and "ValueError" not in r.stderr


# ---- the live gravity ----------------------------------------------------------------------------
def test_the_receding_wall_speed_follows_a_live_gravity_change():
    """Surface's receding-wall rule lets a moving wall go where it recedes faster than sqrt(2 |g| h):
    read from the live gravity, it follows Simulation.set("gravity", ...)."""
    sim = Simulation.from_scene(SCENES / "dam_break_gate.yaml", render=False)
    h = sim.cfg.h
    surf = sim.fluid.surface
    assert abs(surf.follow_speed() - math.sqrt(2 * 9.81 * h)) < 1e-12
    sim.step()
    sim.set("gravity", [3.0, -4.0])
    assert abs(surf.follow_speed() - math.sqrt(2 * 5.0 * h)) < 1e-12
    sim.set("gravity", [0.0, 0.0])
    assert surf.follow_speed() == 0.0


def test_a_clamp_of_pieces_may_lie_in_a_wall_but_not_in_another_body():
    dx = 0.0025
    raw = _plate_at_a_wall(dx, {"pieces": [{"box": {"min": [-3 * dx, -T / 2], "max": [0.0, T / 2]}},
                                           {"circle": {"center": [L + 0.01, 0.0], "radius": 0.01}}]})
    build_scene(raw)  # the first piece inside the wall
    raw["solids"]["other"] = {"shape": {"box": {"min": [L + 0.005, 0.0], "max": [L + 0.03, 0.02]}},
                              "material": MATERIAL}
    with pytest.raises(SceneError, match="solids.plate.clamp .*overlaps solids.other"):
        build_scene(raw)


# ---- contact: free bodies on the walls and on each other -----------------------------------------
S = 0.002  # the blocks' spacing


def _drop_scene(gap=0.005, end=0.3, rho=1500.0, E=1.0e6, others=None, gravity=(0.0, -9.81), walls=True, **solver):
    """A free elastic block 4 cm square (E 1 MPa, 1,500 kg/m^3) `gap` above the floor of a tank, no water
    (walls and solids only); `others`: more bodies."""
    raw = {"name": "drop", "domain": {"min": [-0.05, -0.05], "max": [0.15, 0.2]}, "resolution": {"dx": S},
           "time": {"end": end}, "gravity": list(gravity),
           "solids": {"block": {"shape": {"box": {"min": [0.03, gap], "max": [0.07, gap + 0.04]}},
                                "material": {"density": rho, "youngs_modulus": E, "poisson": 0.3}}},
           "output": {"every": end / 10, "frames": False, "video": False, "probe_every": 0.001},
           "stability": {"energy_growth": 1.0e9}}  # gravity works on the falling block: no energy budget
    if walls:
        raw["walls"] = {"tank": {"shape": {"box_outline": {"min": [0.0, 0.0], "max": [0.1, 0.18]}}, "open_top": True}}
    raw["solids"].update(others or {})
    if solver:
        raw["solid_solver"] = solver
    return Simulation(build_scene(raw), render=False)


def _total_energy(sim, g=9.81):
    """Kinetic + elastic + gravity's potential energy of the solids [J/m] (the contact's own energy left
    out: read it where no particle is pressed in)."""
    e = sim.solid.energy()
    y = sim.particles()["solid"]["x"][:, 1]
    return e["kinetic"] + e["elastic"] + float((sim.solid._mass_np * g * y).sum())


def test_a_free_block_dropped_on_the_floor_rebounds_without_gaining_energy_and_comes_to_rest_on_it():
    """No water: the block falls 5 mm (impact energy m g gap = 0.118 J/m at 0.31 m/s), bounces and settles.
    Its particles never pass the floor's face: the lowest centre stays above half a spacing less 10 % (measured
    0.975 mm against 1 mm: 2.5 % of a spacing pressed in); it leaves the floor after the impact (it does not stick);
    its energy once it is off the floor again is no more than before the impact (the contact's damping and the
    solid's artificial viscosity take 25 % out at the first bounce); and once at rest (0.25-0.3 s) it moves less
    than 1 mm and sits with its lowest row half a spacing above the face."""
    sim = _drop_scene()
    e0 = _total_energy(sim)
    impact = 1500.0 * 0.04 ** 2 * 9.81 * 0.005
    rows = []
    while sim.t < sim.cfg.time.end - 1e-12:
        sim.step()
        x = sim.particles()["solid"]["x"]
        rows.append((sim.t, x[:, 1].min(), _total_energy(sim), x[:, 1].mean(), x[:, 0].mean()))
    t, ymin, e, yc, xc = np.array(rows).T
    assert ymin.min() > 0.5 * S - 0.1 * S, ymin.min()
    hit = np.argmax(ymin < 0.5 * S + 0.05 * S)  # the first step pressed in
    off = hit + np.argmax(ymin[hit:] > 0.5 * S + 0.5 * S)  # then off the floor by half a spacing again
    assert ymin[hit] < 0.5 * S + 0.05 * S and off > hit, "no rebound"
    assert e[off] <= e0 + 0.01 * impact, (e[off] - e0) / impact
    assert e[off] > e0 - 0.5 * impact  # a bounce, not a stop
    rest = t >= 0.25
    assert np.ptp(yc[rest]) < 1e-3 and np.ptp(xc[rest]) < 1e-3
    assert abs(ymin[rest].mean() - 0.5 * S) < 0.05 * S


@pytest.mark.parametrize("speed", [0.3, 0.02])
def test_a_block_sliding_on_the_floor_keeps_its_speed(speed):
    """The contact is normal only and its face is smooth along the wall (the kernel sum over the wall's lattice):
    a block resting on the floor under gravity and sliding at 0.3 or 0.02 m/s keeps its horizontal speed within
    4e-4 m/s over 0.15 s (2 % of the slow one; measured up to 0.4e-4 and 2.0e-4 m/s: the face's 0.07 % ripple along
    the wall, which the slow block crosses in 0.1 s a spacing) and stays on the floor's face; a lattice-bumpy face would snag the slow one (a dimple 0.13 dx deep
    holds a block slower than sqrt(2 g 0.13 dx) = 0.07 m/s)."""
    sim = _drop_scene(gap=0.0, end=0.15)
    raw = load_raw_dict(sim.cfg)
    raw["solids"]["block"]["shape"]["box"] = {"min": [0.005, 0.0], "max": [0.045, 0.04]}
    raw["solids"]["block"]["initial_velocity"] = {"uniform": {"value": [speed, 0.0]}}
    sim = Simulation(build_scene(raw), render=False)
    while sim.t < sim.cfg.time.end - 1e-12:
        sim.step()
        p = sim.particles()["solid"]
        assert abs(p["v"][:, 0].mean() - speed) < 4e-4
        assert abs(p["x"][:, 1].min() - 0.5 * S) < 0.05 * S


def _pusher_run(moving, u=0.1, face0=0.027, stop=0.12, end=0.12):
    """A pusher wall (a box of wall particles 4 mm over the frictionless floor, its face at face0) and the 4 cm block
    resting 3 mm from it: moving, the pusher runs into the block at u and stops at `stop`; still, the block slides
    into it at -u. Returns t, the block's mean horizontal velocity and its gap to the pusher's face."""
    raw = load_raw_dict(_drop_scene(gap=0.0, end=end).cfg)
    pusher = {"shape": {"box": {"min": [0.015, 0.004], "max": [face0, 0.03]}}}
    if moving:
        pusher["motion"] = {"table": {"t": [0.0, stop, stop + 1e-4], "velocity": [[u, 0.0], [u, 0.0], [0.0, 0.0]]}}
    else:
        raw["solids"]["block"]["initial_velocity"] = {"uniform": {"value": [-u, 0.0]}}
    raw["walls"]["pusher"] = pusher
    sim = Simulation(build_scene(raw), render=False)
    rows = []
    while sim.t < sim.cfg.time.end - 1e-12:
        sim.step()
        p = sim.particles()["solid"]
        face = face0 + (u * min(sim.t, stop) if moving else 0.0)
        rows.append((sim.t, p["v"][:, 0].mean(), p["x"][:, 0].min() - face))
    return np.array(rows).T


def test_a_moving_wall_strikes_a_free_block_as_a_still_wall_would_in_its_own_frame():
    """Galilean invariance of the contact with a moving wall: a pusher wall running at u = 0.1 m/s into a block at rest
    on the frictionless floor sends it off at u (1 + e), e the restitution that the same wall, still, gives the block
    sliding into it at u (its rebound speed e u): within 5 % of u. While they touch, no block particle passes the
    pusher's face (the lowest x stays more than 0.4 of a spacing off it), e lies in (0, 1] (no energy gained in the
    wall's frame), and the block leaves the pusher (the gap opens past 1 mm by 0.12 s: not held). Measured: e =
    0.787, the block off at 0.1786 m/s against u (1 + e) = 0.1787 m/s."""
    u = 0.1
    t, vx, gap = _pusher_run(True, u)
    ts, vs, gs = _pusher_run(False, u)
    e = vs[-1] / u  # the still wall's restitution
    assert 0.0 < e <= 1.0 + 1e-3, e
    hit = (t > 0.07) & (t <= 0.12)
    assert np.all(np.abs(vx[hit] - u * (1.0 + e)) < 0.05 * u), (vx[hit].mean(), u * (1.0 + e))
    assert gap.min() > 0.4 * S and gs.min() > 0.4 * S, (gap.min() / S, gs.min() / S)
    assert gap[t <= 0.12][-1] > 0.001, gap[t <= 0.12][-1]


def test_a_block_without_damping_bounces_off_the_floor_elastically():
    """With the contact's damping and the solid's artificial viscosity off, the contact stores and gives back
    the impact: the energy off the floor after the bounce is within 5 % of the impact energy of the energy
    before (the contact is conservative; measured within 2.3 %: the Hooke-Almansi law's own drift)."""
    sim = _drop_scene(end=0.07, contact={"damping": 0.0}, artificial_viscosity={"alpha": 0.0})
    e0 = _total_energy(sim)
    impact = 1500.0 * 0.04 ** 2 * 9.81 * 0.005
    seen = False
    while sim.t < sim.cfg.time.end - 1e-12:
        sim.step()
        ymin = sim.particles()["solid"]["x"][:, 1].min()
        seen |= ymin < 0.55 * S
        if seen and ymin > S:
            assert abs(_total_energy(sim) - e0) < 0.05 * impact, (_total_energy(sim) - e0) / impact
    assert seen


def test_two_free_bodies_pressed_together_do_not_overlap_and_keep_their_momentum():
    """Two 4 cm blocks 1 cm apart meet at 1 m/s (no gravity, no walls): their particles stay more than 0.9 of a
    spacing apart (measured 0.98 without damping, 0.97 with), the total momentum stays zero to rounding (each
    pair's contact forces are equal and opposite), the energy does not grow (undamped, Saint Venant-Kirchhoff:
    measured +0.13 % after the bounce; the damping and the artificial viscosity take 41 % out) and they part."""
    for damped in (False, True):
        mat = {"density": 1500.0, "youngs_modulus": 1.0e6, "poisson": 0.3, "model": "saint_venant_kirchhoff"}
        bodies = {name: {"shape": {"box": {"min": [x0, y0], "max": [x0 + 0.04, y0 + 0.04]}}, "material": mat,
                         "initial_velocity": {"uniform": {"value": [v, 0.0]}}}
                  for name, x0, y0, v in (("block", 0.0, 0.05, 0.5), ("other", 0.05, 0.06, -0.5))}
        solver = {} if damped else {"contact": {"damping": 0.0}, "artificial_viscosity": {"alpha": 0.0}}
        sim = _drop_scene(end=0.04, gravity=(0.0, 0.0), walls=False, others=bodies, **solver)
        e0 = sim.solid.energy()["kinetic"]
        blk = sim.solid._block_np
        closest = np.inf
        while sim.t < sim.cfg.time.end - 1e-12:
            sim.step()
            x = sim.particles()["solid"]["x"]
            closest = min(closest, np.linalg.norm(x[blk == 0][:, None] - x[blk == 1][None], axis=-1).min())
            assert np.abs(sim.solid.momentum()).max() < 1e-12 * 1500 * 0.04 ** 2
        assert closest > 0.9 * S, closest / S
        e = sim.solid.energy()
        assert e["kinetic"] + e["elastic"] <= e0 * 1.01
        if damped:
            assert e["kinetic"] + e["elastic"] < 0.9 * e0
        v = sim.particles()["solid"]["v"]
        assert v[blk == 0, 0].mean() < 0 < v[blk == 1, 0].mean()  # parted


# ---- Archimedes: free bodies in still water ------------------------------------------------------
D_WATER, H_BLOCK, W_BLOCK = 0.25, 0.1, 0.2  # still water depth; the block's height and width


def _floating(rho_s, E, dx, end, at_draft=False, tank=0.5):
    """A free block 0.2 m wide, 0.1 m tall in a tank `tank` wide of still water 0.25 m deep: at rest at its
    draft rho_s / rho_f x 0.1 (its bottom on the water's lattice: no carving gap under it), or released from
    rest 5 mm above the water. A square block of half water's density would roll over: its metacentric
    height is B/6 + B/4 - B/2 < 0 (this one's, 2B/3 + B/4 - B/2 = 0.042 m)."""
    draft = rho_s / 1000.0 * H_BLOCK
    y0 = D_WATER - draft if at_draft else D_WATER + 0.005
    x0 = 0.5 * (tank - W_BLOCK)
    raw = {"name": "float", "domain": {"min": [-0.05, -0.05], "max": [tank + 0.05, 0.6]}, "resolution": {"dx": dx},
           "time": {"end": end}, "gravity": [0.0, -9.81],
           "fluids": {"water": {"shape": {"box": {"min": [0.0, 0.0], "max": [tank, D_WATER]}}}},
           "walls": {"tank": {"shape": {"box_outline": {"min": [0.0, 0.0], "max": [tank, 0.5]}}, "open_top": True}},
           "solids": {"block": {"shape": {"box": {"min": [x0, y0], "max": [x0 + W_BLOCK, y0 + H_BLOCK]}},
                                "material": {"density": rho_s, "youngs_modulus": E, "poisson": 0.3}}},
           "probes": {"load": {"kind": "fluid_force", "body": "block"}},
           "output": {"every": end / 10, "frames": False, "video": False},
           "stability": {"energy_growth": 1.0e9}}  # the block falls into the water: gravity's work
    return Simulation(build_scene(raw), render=False), draft


def _afloat(sim):
    """(draft, tilt in degrees, centre height, lowest face) of the block: the water's level by the tank's side
    walls (its top particles + dx/2) less the block's bottom face (its bottom row + solid_dx/2)."""
    p = sim.particles()
    X0, x, sdx = p["solid"]["X0"], p["solid"]["x"], sim.cfg.solid_dx
    bottom = np.abs(X0[:, 1] - X0[:, 1].min()) < 1e-9
    tilt = math.degrees(math.atan(np.polyfit(x[bottom, 0], x[bottom, 1], 1)[0]))
    f = p["fluid"]["x"]
    tank = sim.cfg.walls["tank"].shape.box_outline.max[0]
    side = (f[:, 0] < 0.05) | (f[:, 0] > tank - 0.05)
    level = f[side, 1].max() + 0.5 * sim.cfg.dx
    return level - (x[bottom, 1].mean() - 0.5 * sdx), tilt, x[:, 1].mean(), x[:, 1].min() - 0.5 * sdx


def _float_run(sim, every=10):
    rows = []
    while sim.t < sim.cfg.time.end - 1e-12:
        sim.advance()  # an UnstableError fails the test
        if sim.steps % every == 0:
            rows.append((sim.t, *_afloat(sim)))
    return np.array(rows).T


def test_a_block_of_half_waters_density_placed_at_its_draft_stays_there():
    """E 0.5 MPa, 500 kg/m^3, at its draft 50 mm, water 5 mm: over 0.5 s its centre stays within 1 mm of rest
    (measured 0.84 mm: the carved band along its sides filling), its draft within 5 % (49.7-50.8 mm), tilt under
    0.1 degree, and the water's mean vertical load is its weight, 98.1 N/m, within 2 % (measured 98.08)."""
    sim, draft = _floating(500.0, 0.5e6, 0.005, 0.5, at_draft=True)
    y_rest = sim.particles()["solid"]["x"][:, 1].mean()
    t, d, tilt, yc, face = _float_run(sim)
    assert np.abs(yc - y_rest).max() < 1e-3
    assert np.abs(d / draft - 1).max() < 0.05
    assert np.abs(tilt).max() < 0.1
    pr = sim.probes()
    weight = 500.0 * W_BLOCK * H_BLOCK * 9.81
    assert pr["load_fy"][pr["t"] > 0].mean() == pytest.approx(weight, rel=0.02)


def test_a_block_denser_than_water_sinks_lands_and_rests_on_the_floor():
    """1,500 kg/m^3, E 1 MPa, released 5 mm above the water (10 mm spacing, 2 s): it sinks, lands on the floor by
    ~0.8 s and rests: over the last second its centre moves under 1 mm (measured 0.02 mm) at the floor's height
    (its centre half its height up, within a tenth of a spacing), its faces level (tilt under 1 degree), and no
    particle passes the floor: the lowest face stays within 5 % of a spacing of it (measured 0.65 % in)."""
    sim, _ = _floating(1500.0, 1.0e6, 0.01, 2.0)
    t, d, tilt, yc, face = _float_run(sim)
    last = t >= 1.0
    assert np.ptp(yc[last]) < 1e-3
    assert abs(yc[last].mean() - 0.5 * H_BLOCK) < 0.1 * 0.01
    assert np.abs(tilt[last]).max() < 1.0
    assert face.min() > -0.05 * 0.01


@pytest.mark.slow
@pytest.mark.parametrize("E", [0.5e6, 5.0e6])
def test_archimedes_a_block_of_half_waters_density_released_above_still_water_floats_at_its_draft(E):
    """The shipped scene scenes/floating_block.yaml (the validation's floating_block_E5 / _E0.5), measured by its
    benchmark's metrics (taichi_fsi/benchmarks/floating_block.py: the gauges by the side walls less the bottom
    corners, the fluid_force probe): released from rest 5 mm above still water (5 mm spacing, tank 0.8 m wide, 4 s)
    it plunges to a draft of ~99 mm and bobs; over the whole bob periods of the last second its mean draft is
    rho_s / rho_f x its height, 50 mm, within 5 %, its tilt under 2 degrees and the water's mean vertical load
    its weight, 98.1 N/m, within 5 %. Measured (E 0.5 / 5 MPa): over the whole periods 50.65 / 50.58 mm (+1.3 /
    +1.2 %), tilt 0.97 / 0.49 degrees, load 96.88 / 96.81 N/m. The block still bobs 41 / 42 mm peak to peak at a
    0.75 s period, and the last second holds 1.33 of its periods, so the plain last-second mean the validation
    bounds (draft_error) reads 46.1 / 46.3 mm (-7.7 / -7.4 %) and misses the issue's 5 % there."""
    from taichi_fsi.benchmarks import floating_block
    sim = Simulation.from_scene(SCENES / "floating_block.yaml", render=False,
                                overrides={"solids.block.material.youngs_modulus": E})
    while sim.t < sim.cfg.time.end - 1e-12:
        sim.advance()  # an UnstableError fails the test
    m = floating_block.metrics(sim.cfg, sim.probes(), sim)
    assert m["draft_theory"] == pytest.approx(500.0 / 1000.0 * H_BLOCK)
    assert m["averaged_from_s"] == pytest.approx(3.0, abs=0.01)
    assert abs(m["draft_error_periods"]) < 0.05, m
    assert m["tilt_max_deg"] < 2.0, m
    assert m["weight"] == pytest.approx(500.0 * W_BLOCK * H_BLOCK * 9.81)
    assert abs(m["load_error"]) < 0.05, m
