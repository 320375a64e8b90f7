"""domain.outflow: a fluid particle that leaves the domain (spray over an open tank's wall) is taken
out of the run and counted (remove, the default), or ends the run (stop); a wall particle outside the
domain, or a non-finite fluid position, is an error either way.

The scene: a small free block of water (10 x 5 particles at dx = 20 mm, no pressure at the start)
thrown straight up at 2.58 m/s inside the still tank's open tank (walls up to y = 0.4 m), under a
domain top at 0.45 m: its upper rows rise past the top, the lower ones turn below it and fall back."""
import json
import re

import numpy as np
import pytest

from taichi_fsi.fluid.particles import Kind, PClass
from taichi_fsi.simulation import Simulation

from conftest import SCENES

TANK = SCENES / "hydrostatic.yaml"
LO, HI = (-0.1, -0.1), (0.6, 0.45)
THROWN = {"resolution.dx": 0.02, "time.end": 0.3, "domain.max": list(HI), "shifting.scheme": "none",
          "fluids.water.shape.box.min": [0.15, 0.05], "fluids.water.shape.box.max": [0.35, 0.15],
          "fluids.water.initial_pressure": "zero"}
V0 = 2.58  # m/s upwards: a rise of v^2 / 2 g = 0.34 m, from rows at y = 0.06 .. 0.14 m


def _thrown(outflow=None, end=None, **kw):
    over = dict(THROWN)
    if outflow is not None:
        over["domain.outflow"] = outflow
    if end is not None:
        over["time.end"] = end
    sim = Simulation.from_scene(TANK, overrides=over, render=False, **kw)
    ps = sim.fluid.ps
    v = ps.v.to_numpy()
    v[ps.kind.to_numpy() == int(Kind.FLUID)] = [0.0, V0]
    ps.v.from_numpy(v)
    return sim


def _outside(x):
    return (x[:, 0] < LO[0]) | (x[:, 0] > HI[0]) | (x[:, 1] < LO[1]) | (x[:, 1] > HI[1])


def test_spray_over_the_top_is_removed_counted_and_out_of_every_pass(tmp_path):
    """Stepped by hand: in each step exactly the fluid particles whose prediction r* = x + dt u leaves
    the domain are taken out (kind GONE, parked: v = p = 0, IDLE, in the grid's parking cell), none is
    in a snapshot or in any unknown's PPE pair list, the fluid left in the run plus the removed is the fluid of the start; the
    run reaches its end, and summary.json counts them and names the first one out."""
    sim = _thrown(out_dir=tmp_path)
    ps, ppe, surf = sim.fluid.ps, sim.fluid.ppe, sim.fluid.surface
    n0 = ps.n_fluid
    seen, first = np.zeros(n0, bool), None
    while sim.t < sim.cfg.time.end - 1e-12:
        x, v = ps.numpy(ps.x)[:n0], ps.numpy(ps.v)[:n0]
        t, step = sim.t, sim.steps
        sim.step()
        rs = x + sim.last_dt * v  # the step's r*
        gone = ps.gone()
        new = gone & ~seen
        assert np.array_equal(new, _outside(rs) & ~seen), f"step {step}"
        if new.any() and first is None:
            first = (t, step, new, rs)
        seen = gone
        assert sim.particles_removed == int(gone.sum())
        assert len(sim.particles()["fluid"]["x"]) + sim.particles_removed == n0  # the mass left in the run
        parked = np.flatnonzero(ps.kind.to_numpy()[:ps.n] == int(Kind.GONE))  # slots, cell order
        if len(parked):
            g = ps.grid  # last in cell order, in the parking cell past the real ones
            assert np.array_equal(parked, np.arange(int(g.cell_start[g.nx * g.ny]), ps.n))
            cls = surf.cls.to_numpy()
            assert np.all(cls[parked] == PClass.IDLE)
            assert np.all(ps.v.to_numpy()[parked] == 0.0) and np.all(ps.p.to_numpy()[parked] == 0.0)
            rows = np.flatnonzero(np.isin(cls[:ps.n], (PClass.INTERIOR, PClass.BLEND, PClass.BOUNDARY)))
            cnt, idx = ppe.pairs.count.to_numpy(), ppe.pairs.index.to_numpy()
            assert np.all(cnt[rows] <= ppe.pairs.per_row)  # every unknown's neighbours are in its list
            assert not np.isin(parked, np.concatenate([idx[i, :cnt[i]] for i in rows])).any()
    s = sim.run()  # at the end already: the summary
    assert s["status"] == "ok", s["message"]
    assert 0 < s["particles_removed"] < n0  # the upper rows left, the lower ones stayed
    assert s["particles_removed"] == int(seen.sum())
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["particles_removed"] == s["particles_removed"]
    fr = saved["first_removal"]
    t, step, new, rs = first
    assert (fr["t"], fr["step"]) == (t, step) and new[fr["particle"]]  # one of the first step's, at its r*
    assert fr["y"] > HI[1] and np.allclose([fr["x"], fr["y"]], rs[fr["particle"]], rtol=0, atol=1e-12)


def test_with_stop_the_first_particle_out_ends_the_run_naming_it_as_remove_records_it():
    stop = _thrown("stop").run()
    assert stop["status"] == "unstable"
    m = re.fullmatch(r"fluid particle (\d+) at \(([^,]+), ([^)]+)\) left the domain at step (\d+), t = (\S+) s",
                     stop["message"])
    assert m, stop["message"]
    assert stop["particles_removed"] == 0 and stop["first_removal"] is None
    fr = _thrown("remove").run(until=0.25)["first_removal"]  # time.end sets the steps: the same one
    assert int(m[1]) == fr["particle"] and int(m[4]) == fr["step"]
    assert (m[2], m[3], m[5]) == (f"{fr['x']:.6g}", f"{fr['y']:.6g}", f"{fr['t']:.6g}")


@pytest.mark.parametrize("what", ["wall", "nan"])
def test_a_wall_particle_outside_the_domain_or_a_nan_fluid_position_is_still_an_error(what):
    """Outflow is for fluid that leaves the domain: a wall particle moved out of it (a scene error in
    motion) or a fluid particle at NaN (garbage) ends the run, under remove too."""
    sim = _thrown(end=0.05)
    ps = sim.fluid.ps
    x, kind, oid = ps.x.to_numpy(), ps.kind.to_numpy(), ps.oid.to_numpy()
    kd = Kind.WALL if what == "wall" else Kind.FLUID
    i = int(np.flatnonzero(kind[:ps.n] == int(kd))[0])
    x[i] = [0.3, 0.5] if what == "wall" else [np.nan, 0.1]
    ps.x.from_numpy(x)
    s = sim.run()
    assert s["status"] == "unstable" and "left the domain at step 0" in s["message"]
    k = int(oid[i]) - (ps.n_fluid if what == "wall" else 0)
    assert s["message"].startswith(f"{kd.name.lower()} particle {k} at (")
    assert s["particles_removed"] == 0


def test_a_resumed_run_counts_the_removed_particles_as_an_unbroken_run(tmp_path):
    full = _thrown(out_dir=tmp_path / "full")
    a = full.run()
    part = _thrown(out_dir=tmp_path / "broken")
    part.run(until=0.21, checkpoint_every=0.21)
    assert 0 < part.particles_removed < a["particles_removed"]  # some out before the checkpoint, some after
    resumed = Simulation.resume(tmp_path / "broken", render=False)
    assert resumed.particles_removed == part.particles_removed and resumed.first_removal == part.first_removal
    b = resumed.run()
    assert (b["particles_removed"], b["first_removal"]) == (a["particles_removed"], a["first_removal"])
    assert b["fluid_dt_limits"] == a["fluid_dt_limits"] and sum(a["fluid_dt_limits"].values()) == a["steps"]
    assert json.loads((tmp_path / "broken" / "summary.json").read_text())["first_removal"] == a["first_removal"]
    np.testing.assert_array_equal(resumed.particles()["fluid"]["x"], full.particles()["fluid"]["x"])
