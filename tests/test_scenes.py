"""Every shipped scene (scenes/*.yaml), built from its own file at a coarse resolution and stepped a
little, against the physics it must show from its first steps: water that stays in its tank with the
bottom pressure of potential flow, equal and opposite coupling forces and a load of the right sign and
size on the elastic bodies, an elastic plate that swings as the beam theory says and keeps its energy.

Each scene is built once for the module (``_run``: the first test that needs it builds and steps it;
the others read what that run recorded). The overrides are the coarse ones of scripts/bit_guard.py,
except the gate's (see ``COARSE``); nothing is written (no output folder, ``render=False``).
"""
import math

import numpy as np
import pytest

from taichi_fsi.simulation import Simulation

from conftest import SCENES

RHO, G = 1000.0, 9.81

COARSE = {
    "hydrostatic": {"resolution.dx": 0.025},
    "dam_break": {"resolution.dx": 0.0097},
    "dam_break_dfsph": {"resolution.dx": 0.03},
    "dam_break_lobovsky": {"resolution.dx": 0.015},
    # bit_guard's 5 / 2.5 mm gate (and 4 / 2 mm) blows up within ~10 steps with the scene's mobile solid: the
    # load flips sign every step and doubles (66, -183, 420, -996, 1963, -6400 N/m); at 3 / 1.5 mm it settles
    "dam_break_elastic_gate": {"resolution.dx": 0.003, "resolution.solid_dx": 0.0015},
    "elastic_baffle": {"resolution.dx": 0.006, "resolution.solid_dx": 0.003},
    "oscillating_plate": {"resolution.dx": 0.004, "solids.plate.clamp.box.min": [-0.012, -0.01]},
    "walkthrough": {"resolution.dx": 0.01, "resolution.solid_dx": 0.0025},
    "beach": {"resolution.dx": 0.01},  # its cylinder's radius 3 dx
    "dam_break_gate": {"resolution.dx": 0.0097},
    "dam_break_lobovsky_gate": {"resolution.dx": 0.015},
    "wave_maker": {"resolution.dx": 0.015},  # d / dx = 13; its tank's 3 layers inside the 5 cm margin
    "standing_wave": {"resolution.dx": 0.02},  # d / dx = 12.5
    "floating_block": {"resolution.dx": 0.01},  # its draft 5 dx
    "sinking_block": {"resolution.dx": 0.008, "resolution.solid_dx": 0.004},  # the block 5 dx wide
    "hydrostatic_plate": {"resolution.solid_dx": 0.002},  # the plate 4 particles thick
}
MOVING = ["dam_break_gate", "dam_break_lobovsky_gate", "wave_maker"]  # scenes with a moving wall
# the README's walkthrough scene is a column against the left wall too; its post stays dry for these steps;
# so is the beach's: its cylinder (a circle wall, 7 dx from the column) and beach (a wall polygon) wait downstream
FLUID_ONLY = ["dam_break", "dam_break_dfsph", "dam_break_lobovsky", "hydrostatic", "walkthrough", "beach"]
# the rest: 20; the baffle until its impact; the walkthrough's coarse column (10 x 20 particles) to t sqrt(g/H)
# = 0.17, where its released-column pressure is read: at its 18th step (0.20) the floor pressure jumps by 75 Pa
# (4 % of rho g H) and reads 25 % over the t = 0+ reference by the 20th
STEPS = {"dam_break_elastic_gate": 30, "oscillating_plate": 20, "walkthrough": 16, "floating_block": 60}
BAFFLE_IMPACT_WINDOW = 0.02  # s of contact stepped and checked after the water first loads the baffle


def test_every_shipped_scene_is_covered_here():
    """A new scene file needs a case in COARSE (and its checks) here."""
    assert sorted(p.stem for p in SCENES.glob("*.yaml")) == sorted(COARSE)


# ---- the shared runs ----------------------------------------------------------------------------------
_RUNS = {}


def _tank(cfg):
    """(inner min, inner max, open top) of the scene's tank."""
    w = cfg.walls["tank"]
    return np.asarray(w.shape.box_outline.min, float), np.asarray(w.shape.box_outline.max, float), w.open_top


def _fluid_record(sim, rec, lo, hi, open_top):
    """What every fluid step must keep: no particle through a wall or out of the tank's inner box by more
    than dx / 2, a converged finite solve; and the energies and the lowest pressure of the step."""
    f = sim.particles()["fluid"]
    x, dx = f["x"], sim.cfg.dx
    out = (x[:, 0] < lo[0] - 0.5 * dx) | (x[:, 0] > hi[0] + 0.5 * dx) | (x[:, 1] < lo[1] - 0.5 * dx)
    if not open_top:
        out |= x[:, 1] > hi[1] + 0.5 * dx
    m = RHO * dx * dx
    rec["through_wall"].append(sim.fluid.wall_penetration())
    rec["outside"].append(int(out.sum()))
    rec["health"].append(sim.fluid.health())
    rec["pcg_converged"].append(bool(sim.fluid.last_stats["pcg_converged"]))
    rec["n_fluid"].append(len(x))
    rec["kinetic"].append(0.5 * m * float(np.sum(f["v"] ** 2)))
    rec["potential"].append(m * G * float(np.sum(x[:, 1])))
    rec["p_min"].append(float(f["p"].min()))


def _run(name):
    """The scene built from its file with COARSE[name] and stepped: (sim, per-step record)."""
    if name in _RUNS:
        return _RUNS[name]
    sim = Simulation.from_scene(SCENES / f"{name}.yaml", overrides=dict(COARSE[name]), render=False)
    keys = ("t", "dt", "through_wall", "outside", "health", "pcg_converged", "n_fluid", "kinetic", "potential",
            "p_min", "f_fs", "f_sf", "tip", "front", "level", "solid_energy", "load", "momentum")
    rec = {k: [] for k in keys}
    tip = None
    if sim.solid is not None:
        body = next(iter(sim.cfg.solids))
        at = {"oscillating_plate": (0.2, 0.0), "dam_break_elastic_gate": (0.105, 0.0),
              "elastic_baffle": (0.286, 0.08), "walkthrough": (0.25, 0.06),
              "floating_block": (0.3, 0.255)}[name]  # the scenes' tip probes (the block's bottom corner)
        tip = sim.solid.add_points([sim.solid.nearest_particle(body, at)], [at])
        rec["tip0"] = sim.solid.point_displacements(tip)[0].copy()
        rec["solid_energy0"] = sim.solid.energy()
        rec["v_tip0"] = sim.solid.snapshot()["v"][sim.solid.nearest_particle(body, at)].copy()
        rec["momentum0"] = np.array(sim.solid.momentum(), float)
    if sim.fluid is not None:
        lo, hi, open_top = _tank(sim.cfg)
        f0 = sim.particles()["fluid"]
        rec["n_fluid0"] = len(f0["x"])
        rec["potential0"] = RHO * sim.cfg.dx ** 2 * G * float(np.sum(f0["x"][:, 1]))
    t_wet = None
    while True:
        sim.step()
        rec["t"].append(sim.t)
        rec["dt"].append(sim.last_dt)
        if sim.fluid is not None:
            _fluid_record(sim, rec, lo, hi, open_top)
            rec["front"].append(sim.fluid.query.front())
        if sim.coupling is not None:
            f_fs, f_sf = sim.coupling.exchange()
            rec["f_fs"].append(np.array(f_fs))
            rec["f_sf"].append(np.array(f_sf))
            if name == "elastic_baffle":
                rec["level"].append(float(sim.fluid.query.water_level([[0.27, 0.0]])[0]))  # 16 mm upstream
                if t_wet is None and np.abs(f_fs).max() > 0:
                    t_wet = sim.t
        if tip is not None:
            rec["tip"].append(sim.solid.point_displacements(tip)[0].copy())
            rec["solid_energy"].append(sim.solid.energy())
            rec["load"].append(sim.solid.fluid_force([body]).reshape(-1).copy())  # the load the body carried
            rec["momentum"].append(np.array(sim.solid.momentum(), float))
        if name == "elastic_baffle":
            assert sim.t < 0.2, "the water has not reached the baffle by 0.2 s"
            if t_wet is not None and sim.t >= t_wet + BAFFLE_IMPACT_WINDOW:
                break
        elif len(rec["t"]) >= STEPS.get(name, 20):
            break
    rec["t_wet"] = t_wet
    for k in ("t", "dt", "front", "level", "kinetic", "potential", "p_min"):
        rec[k] = np.asarray(rec[k], float)
    for k in ("f_fs", "f_sf", "tip", "load", "momentum"):
        rec[k] = np.asarray(rec[k], float).reshape(-1, 2)
    _RUNS[name] = (sim, rec)
    return _RUNS[name]


def _assert_water_kept(rec):
    steps = len(rec["t"])
    assert steps > 0
    assert rec["through_wall"] == [None] * steps, next((h for h in rec["through_wall"] if h is not None), None)
    assert rec["outside"] == [0] * steps
    assert rec["health"] == [None] * steps
    assert all(rec["pcg_converged"]), rec["pcg_converged"]
    assert rec["n_fluid"] == [rec["n_fluid0"]] * steps


def released_column_pressure(x, y, W, H, modes=4000):
    """p / (rho g) at t = 0+ in a water column of width W and height H released against a wall at x = 0,
    its top (y = H) and free side (x = W) at p = 0, the wall and the floor impermeable (potential flow,
    lap p = 0, dp/dy = -rho g on the floor): p = rho g sum_n c_n cos(k_n y) (1 - cosh(k_n x) / cosh(k_n W)),
    k_n = (2n + 1) pi / (2H), c_n = 2 / (H k_n^2), the Fourier series of H - y."""
    k = (2 * np.arange(modes) + 1) * np.pi / (2 * H)
    c = 2.0 / (H * k * k)
    ratio = np.exp(k * (x - W)) * (1 + np.exp(-2 * k * x)) / (1 + np.exp(-2 * k * W))  # cosh(kx)/cosh(kW)
    return float(np.sum(c * np.cos(k * y) * (1 - ratio)))


# ---- the fluid scenes -----------------------------------------------------------------------------------
@pytest.mark.parametrize("name", FLUID_ONLY)
def test_a_fluid_scene_keeps_its_water_and_reads_the_bottom_pressure_of_potential_flow(name):
    """20 steps of the scene (STEPS). At every step: no fluid particle through a wall (``wall_penetration``) or out
    of the tank's inner box by more than dx / 2, a finite state, a converged PCG. After them the bottom
    pressure at a quarter of the column's width, half a spacing over the floor:

    - the dam breaks (a column against the left wall, t sqrt(g/H) <= 0.25, while the column has not
      yet slumped): the released column's potential-flow pressure (``released_column_pressure``; at the
      dam break's W/H = 0.5 it is 0.34 rho g H, a third of the hydrostatic value), within 10 %
      (measured +5.2 % dam_break, +0.8 % dfsph, +1.1 % lobovsky, +6.7 % walkthrough);
    - the still tank (the water spans the tank): rho g (H - y) within 2 % of rho g H (the P = 0
      condition sits on the water's top, dx/2 over the top row's centres; measured 0.03 %), and no speed
      above 2 % of sqrt(g H).

    And no tension once the start has settled: the lowest pressure of the last step above -2 % rho g H."""
    sim, rec = _run(name)
    _assert_water_kept(rec)
    cfg = sim.cfg
    box = cfg.fluids["water"].shape.box
    W, H = box.max[0] - box.min[0], box.max[1] - box.min[1]
    lo, hi, _ = _tank(cfg)
    at = (box.min[0] + 0.25 * W, 0.5 * cfg.dx)
    p = float(sim.fluid.query.pressure_at([at])[0])
    if np.isclose(W, hi[0] - lo[0]):  # the still tank
        want = RHO * G * (H - at[1])
        assert abs(p - want) < 0.02 * RHO * G * H, (p, want)
        speed = np.hypot(*sim.particles()["fluid"]["v"].T).max()
        assert speed < 0.02 * math.sqrt(G * H), speed
    else:
        assert np.isclose(box.min[0], lo[0])  # a column against the left wall
        assert rec["t"][-1] * math.sqrt(G / H) <= 0.25
        want = RHO * G * released_column_pressure(at[0] - lo[0], at[1], W, H)
        assert abs(p / want - 1) < 0.10, (p, want, p / (RHO * G * H))
    assert rec["p_min"][-1] > -0.02 * RHO * G * H, rec["p_min"][-1]
    if sim.coupling is not None:  # the walkthrough: the water has not reached its post yet
        assert np.all(rec["f_fs"] == 0) and np.all(rec["f_sf"] == 0)


def test_the_released_column_pressure_is_hydrostatic_for_a_wide_column_and_zero_at_its_free_side():
    """The reference itself: rho g (H - y) far from the free side of a wide column, 0 on the side and top."""
    assert released_column_pressure(0.0, 0.0, 50.0, 1.0) == pytest.approx(1.0, rel=1e-4)
    assert released_column_pressure(0.0, 0.5, 50.0, 1.0) == pytest.approx(0.5, rel=1e-6)
    assert abs(released_column_pressure(1.0, 0.3, 1.0, 1.0)) < 1e-12
    assert abs(released_column_pressure(0.5, 1.0, 1.0, 1.0)) < 1e-12
    assert 0.0 < released_column_pressure(0.25, 0.0, 0.5, 1.0) < 0.5


@pytest.mark.parametrize("name", FLUID_ONLY)
def test_a_fluid_scene_gains_no_more_kinetic_energy_than_the_potential_energy_it_releases(name):
    """Energy: the water starts at rest and nothing drives it but gravity, so at every step its kinetic
    energy is at most the potential energy it has released (the projection and the viscosity only take
    energy out; 2 % for the discretisation), and no step's pressure goes below -5 % rho g H. (A hydrostatic
    start's pressure left on the particles the classes make Dirichlet, a column's free side, would enter the
    first solve as their boundary value: the column solved as if still held, kinetic energy 52 times the
    potential energy released in the dam break, then -0.4 rho g H of tension.)"""
    sim, rec = _run(name)
    released = rec["potential0"] - rec["potential"]
    assert np.all(rec["kinetic"] <= 1.02 * released + 1e-12), np.round(rec["kinetic"] / released, 3)
    H = sim.cfg.fluids["water"].shape.box.max[1]
    assert rec["p_min"].min() > -0.05 * RHO * G * H, rec["p_min"].min() / (RHO * G * H)


@pytest.mark.parametrize("name", MOVING)
def test_a_moving_wall_scene_keeps_its_water_and_moves_its_wall_by_its_law(name):
    """20 steps: no fluid particle through a wall or out of the tank, a finite state, a converged PCG; the
    moving wall's particles where its law puts them (taichi_fsi.motion.place, from their places at t = 0);
    the water past a gate went under it (below the gate's lower edge); the paddle, pushing forward from
    t = 0, gives the water forward momentum."""
    from taichi_fsi.geometry import wall_layout
    from taichi_fsi.motion import place
    sim, rec = _run(name)
    _assert_water_kept(rec)
    cfg = sim.cfg
    wall = next(n for n, w in cfg.walls.items() if w.motion is not None)
    lay = wall_layout(cfg)
    x0 = lay.x[lay.block == lay.names.index(wall)]
    x, _ = place(cfg.walls[wall].motion, x0, sim.t)
    got = sim.particles()["wall"]["x"][sim.fluid.ps.numpy(sim.fluid.ps.blk)[sim.fluid.n_fluid:] ==
                                       lay.names.index(wall)]
    np.testing.assert_allclose(got, x, atol=1e-12)
    if name == "wave_maker":
        assert np.mean(sim.particles()["fluid"]["v"][:, 0]) > 0.0
    else:  # lifted; the water past the gate went under it: below its lower edge
        assert np.min(got[:, 1] - x0[:, 1]) > 0.0
        xf = sim.particles()["fluid"]["x"]
        past = xf[:, 0] > got[:, 0].max()
        assert np.all(xf[past, 1] < got[:, 1].min()), (past.sum(), xf[past, 1].max(), got[:, 1].min())


def test_the_standing_wave_keeps_its_water_and_gains_no_energy_in_its_first_steps():
    """The free standing wave (released at rest, its surface a cosine) 20 steps: its water kept, and at every
    step its kinetic energy at most the potential energy its surface has released (2 %, as the dam breaks):
    nothing drives a free wave."""
    sim, rec = _run("standing_wave")
    _assert_water_kept(rec)
    released = rec["potential0"] - rec["potential"]
    assert released[-1] > 0.0
    assert np.all(rec["kinetic"] <= 1.02 * released + 1e-9 * released[-1]), np.round(rec["kinetic"] / released, 3)


def test_the_beach_surge_passes_its_cylinder_and_climbs_its_beach_keeping_out_of_both():
    """The beach (a circle wall and a wall polygon in the tank) at its coarse dx = 1 cm, stepped to 0.3 s
    (321 steps), past what the 20 steps above see: at every step no fluid particle through a wall (the
    cylinder's and the beach's particles among them) or out of the tank, a finite state and a converged
    solve, and no more kinetic energy than the potential energy released (2 %). The surge passes the
    cylinder (x 0.27-0.33 m) and climbs the 1:4 beach (from x = 0.4 m): its front beyond x = 0.6 m by
    0.3 s (measured 0.73 m), no fluid particle nearer than dx / 2 to a wall particle at the end
    (measured 0.67 dx) and none inside the cylinder."""
    sim = Simulation.from_scene(SCENES / "beach.yaml", overrides=dict(COARSE["beach"]), render=False)
    lo, hi, open_top = _tank(sim.cfg)
    rec = {k: [] for k in ("through_wall", "outside", "health", "pcg_converged", "n_fluid", "kinetic", "potential",
                           "p_min")}
    x0 = sim.particles()["fluid"]["x"]
    rec["n_fluid0"] = len(x0)
    potential0 = RHO * sim.cfg.dx ** 2 * G * float(np.sum(x0[:, 1]))
    while sim.t < 0.3 - 1e-12:
        sim.step()
        _fluid_record(sim, rec, lo, hi, open_top)
    rec["t"] = [sim.t] * len(rec["n_fluid"])
    _assert_water_kept(rec)
    released = potential0 - np.asarray(rec["potential"])
    assert np.all(np.asarray(rec["kinetic"]) <= 1.02 * released + 1e-12)
    assert sim.fluid.query.front() > 0.6, sim.fluid.query.front()
    x, w = sim.particles()["fluid"]["x"], sim.particles()["wall"]["x"]
    near = np.sqrt(((x[:, None] - w[None]) ** 2).sum(-1)).min(axis=1)
    assert near.min() > 0.5 * sim.cfg.dx, near.min() / sim.cfg.dx
    cyl = sim.cfg.walls["cylinder"].shape.circle
    assert np.all(np.hypot(*(x - np.asarray(cyl.center)).T) > cyl.radius)


# ---- the coupled scenes -------------------------------------------------------------------------------
def _assert_equal_and_opposite(rec, wetted):
    f_fs, f_sf = rec["f_fs"], rec["f_sf"]
    scale = np.abs(f_fs).max(axis=1)
    assert np.all(scale[wetted] > 0)
    bal = np.abs(f_fs + f_sf).max(axis=1)
    assert np.all(bal[wetted] < 1e-9 * scale[wetted]), (bal / np.maximum(scale, 1e-300))[wetted].max()
    assert np.all(np.abs(f_fs[~wetted]) == 0) and np.all(np.abs(f_sf[~wetted]) == 0)


def test_the_elastic_gate_takes_a_downstream_load_below_the_hydrostatic_thrust_and_opens_downstream():
    """The gate (mobile solid in the solve, load unrelaxed), 30 coupled steps (13 ms). At every step the
    net force fluid -> gate is minus the force gate -> fluid to 1e-9 (eq. [47] pairs). The water pushes the
    gate downstream (+x): the load averaged over steps 11-30 is positive and 5-35 % of the hydrostatic
    thrust on its wetted face, rho g (H L - L^2 / 2) = 77.9 N/m: the gate is released with the water, and
    a body this light (the water's added mass ~5 times its own) accelerates with the water next to it,
    which leaves it ~1/6 of the hydrostatic pressure plus its growing elastic reaction (measured ~10 N/m,
    13 %). Its free end moves downstream, faster at each of the last 10 steps."""
    sim, rec = _run("dam_break_elastic_gate")
    _assert_water_kept(rec)
    _assert_equal_and_opposite(rec, np.ones(len(rec["t"]), bool))
    cfg = sim.cfg
    H = cfg.fluids["water"].shape.box.max[1]
    gate = cfg.solids["gate"].shape.box
    L = gate.max[1] - gate.min[1]
    thrust = RHO * G * (H * L - 0.5 * L * L)
    late = slice(10, None)
    mean = np.sum(rec["f_fs"][late, 0] * rec["dt"][late]) / np.sum(rec["dt"][late])
    assert 0.05 * thrust < mean < 0.35 * thrust, (mean, thrust)
    ux = rec["tip"][:, 0] - rec["tip0"][0]
    assert ux[-1] > 0 and np.all(np.diff(ux[-11:]) > 0), ux


def test_the_elastic_baffle_is_still_until_the_surge_arrives_and_then_takes_its_momentum_flux():
    """The baffle, stepped until 0.02 s after the surge from the released column first loads it
    (~250 steps). Until then it carries no load and moves under its weight only: its top swings
about the static compression of a column under its own weight, between 0 and twice it. At every
    wetted step the net force fluid -> baffle is minus the force baffle -> fluid to 1e-9 (eq. [47] pairs).
    The load over the first 0.02 s of contact, averaged in time, points downstream (+x) and is of the
    order of the surge's momentum flux rho U^2 h + rho g h^2 / 2 (U the front's speed over the 0.03-0.01 s ahead of contact, h
    the water level 16 mm upstream of the face): within 0.3-2 times it (measured 0.66: 83 N/m against
    121 + 4 N/m; the hydrostatic part alone is 20 times smaller)."""
    sim, rec = _run("elastic_baffle")
    _assert_water_kept(rec)
    t, t_wet = rec["t"], rec["t_wet"]
    wetted = t >= t_wet
    _assert_equal_and_opposite(rec, wetted)
    # dry: its weight, applied at once, swings its top between 0 and twice the static compression
    # delta = rho_s g L^2 / (2 E) of a column under its own weight (nu = 0: uniaxial), about delta
    body = sim.cfg.solids["baffle"]
    L = body.shape.box.max[1] - body.shape.box.min[1]
    delta = body.material.density * G * L * L / (2 * body.material.E)
    u = rec["tip"][~wetted] - rec["tip0"]
    dt = rec["dt"][~wetted]
    assert np.abs(u[:, 0]).max() < 0.01 * delta
    assert -2.05 * delta < u[:, 1].min() < -1.8 * delta
    assert np.sum(u[:, 1] * dt) / np.sum(dt) == pytest.approx(-delta, rel=0.1)
    win = wetted
    F = np.sum(rec["f_fs"][win, 0] * rec["dt"][win]) / np.sum(rec["dt"][win])
    approach = (t > t_wet - 0.03) & (t < t_wet - 0.01)
    U = np.polyfit(t[approach], rec["front"][approach], 1)[0]
    h = rec["level"][win].mean()
    flux = RHO * U * U * h + 0.5 * RHO * G * h * h
    assert U > 1.0 and h > 2 * sim.cfg.dx, (U, h)  # a surge, resolved
    assert 0.3 * flux < F < 2.0 * flux, (F, flux, U, h)


# ---- the solid scene ------------------------------------------------------------------------------------
def test_the_oscillating_plate_swings_as_the_beam_theory_says_and_keeps_its_energy():
    """20 outer steps (10 ms) of the plate started in its first cantilever mode (artificial viscosity
    off). Its tip moves the way it was started (+y) and follows the thin-plate mode, u = A sin(omega t),
    omega^2 = E T^2 k^4 / (12 rho (1 - nu^2)), A = V0 c0 / omega, within 5 % (measured -2 %); the energy
    moves from kinetic to elastic as sin^2(omega t) (6 % by 10 ms, within 15 % of that share) while the
    total holds within 0.5 % (measured 0.05 %)."""
    sim, rec = _run("oscillating_plate")
    s = sim.cfg.solids["plate"]
    m, box = s.material, s.shape.box
    L, T = box.max[0] - box.min[0], box.max[1] - box.min[1]
    k = s.initial_velocity.cantilever_mode.kL / L
    omega = math.sqrt(m.E * T ** 2 * k ** 4 / (12 * m.density * (1 - m.poisson ** 2)))
    A = s.initial_velocity.cantilever_mode.V0 * math.sqrt(m.K / m.density) / omega
    assert rec["v_tip0"][1] > 0
    uy = rec["tip"][:, 1] - rec["tip0"][1]
    assert np.all(uy > 0)
    want = A * np.sin(omega * rec["t"])
    assert np.abs(uy / want - 1).max() < 0.05, np.round(uy / want - 1, 4)
    e0 = rec["solid_energy0"]["kinetic"] + rec["solid_energy0"]["elastic"]
    total = np.array([e["kinetic"] + e["elastic"] for e in rec["solid_energy"]])
    assert np.abs(total / e0 - 1).max() < 0.005, total / e0
    share = rec["solid_energy"][-1]["elastic"] / e0
    assert share == pytest.approx(math.sin(omega * rec["t"][-1]) ** 2, rel=0.15)


# ---- the free body ----------------------------------------------------------------------------------------
def test_the_floating_block_falls_into_its_water_which_carries_it_and_every_change_of_its_momentum():
    """The free block (no clamp) released 5 mm above still water, 60 coupled steps (81 ms at 1 cm): the water
    stays in its tank; at every step the net force fluid -> block is minus the force block -> fluid to 1e-9
    (eq. [47] pairs); the block's momentum changes by gravity's impulse plus the impulse of the load its particles
    carried (the fluid_force probe's column), nothing else (no wall, no other body), to 1e-9 of gravity's (measured
    3e-16); the water pushes it up at the end (81.7 N/m) and less than it would a block held under water to its full
    height (rho_f g W H = 196 N/m: it has only started to enter), so it falls, slower than in free fall (its momentum
    -2.90 against -7.97 N s/m), and stays level: its bottom corner falls with its centre within a hundredth of a
    spacing plus one step's travel (measured 0.019 dx against 0.049)."""
    sim, rec = _run("floating_block")
    _assert_water_kept(rec)
    wet = np.abs(rec["f_fs"]).max(axis=1) > 0
    assert wet[-1] and np.all(wet[np.argmax(wet):]), wet  # once near the water, loaded at every step
    _assert_equal_and_opposite(rec, wet)
    cfg = sim.cfg
    s = cfg.solids["block"]
    b = s.shape.box
    W, H = b.max[0] - b.min[0], b.max[1] - b.min[1]
    m = float(sim.solid._mass_np.sum())
    assert m == pytest.approx(s.material.density * W * H, rel=1e-9)
    dt = rec["dt"]
    impulse = np.cumsum((rec["load"] + np.array([0.0, -G * m])) * dt[:, None], axis=0)
    dp = rec["momentum"] - rec["momentum0"]
    scale = G * m * rec["t"][-1]
    assert np.abs(dp - impulse).max() < 1e-9 * scale, np.abs(dp - impulse).max() / scale
    fy = rec["load"][:, 1]
    assert fy[-1] > 0 and fy.max() < RHO * G * W * H, fy
    assert dp[-1, 1] < 0 and -dp[-1, 1] < G * m * rec["t"][-1]
    v_centre = dp[-1, 1] / m
    uy = rec["tip"][:, 1] - rec["tip0"][1]
    assert uy[-1] < 0
    centre_drop = float(np.sum(dp[:, 1] / m * dt))  # the centre's fall, from its momentum
    assert abs(uy[-1] - centre_drop) < 0.01 * cfg.dx + abs(v_centre) * dt.max(), (uy[-1], centre_drop)
