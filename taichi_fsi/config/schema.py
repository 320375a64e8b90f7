"""The whole scene, :class:`SceneConfig`, with its probes, output and stability sections; the
sections it holds come from ``bodies`` and ``solvers``."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, List, Optional

from .bodies import Domain, FluidBlock, Resolution, SolidBlock, TimeConfig, WallBlock
from .fields import SceneError, Vec2, at_least_one, opt, positive, req
from .solvers import FluidSolverConfig, ShiftingConfig, SolidSolverConfig


PROBE_KINDS = ("solid_point", "fluid_front", "pressure", "fluid_max_speed", "water_level", "fluid_force")
PRESSURE_PROBE_METHODS = ("shepard", "wall_extrapolated")  # FluidSolver.pressure_at codes 0, 1


@dataclass(frozen=True)
class Probe:
    kind: str = req("solid_point (displacement of a material point: columns <name>_ux, <name>_uy), fluid_front (largest "
                    "fluid x: <name>), pressure (kernel-interpolated fluid pressure at `at`: <name>), fluid_max_speed "
                    "(largest fluid particle speed of the last step: <name>), water_level (height of the water column "
                    "standing at x = at[0] above at[1], a wave gauge: <name>), fluid_force (the relaxed eq. [47] load on a "
                    "solid body per unit depth: <name>_fx, <name>_fy in N/m)", choices=PROBE_KINDS)
    body: Optional[str] = opt(None, "solid_point, fluid_force: the solid block; fluid_front: the fluid block (default all fluid)")
    at: Optional[Vec2] = opt(None, "solid_point: reference position of the material point, its displacement carried from "
                             "the nearest particle by that particle's deformation gradient, U_a + (F_a - I)(at - X_a); "
                             "pressure: sample point; water_level: (gauge x, the height it measures from, e.g. the "
                             "floor)", "m")
    method: str = opt("shepard", "pressure: shepard (Shepard-normalised kernel sum over fluid and in-solve boundary "
                      "particles) or wall_extrapolated (fluid particles only, each value carried hydrostatically to the "
                      "point, P_f + rho g . (x - x_f): a sensor on a wall face)", choices=PRESSURE_PROBE_METHODS)

    def validate(self, path):
        if self.kind in ("solid_point", "pressure", "water_level") and self.at is None:
            raise SceneError(f"{path}.at: required for a {self.kind} probe")
        if self.kind in ("solid_point", "fluid_force") and self.body is None:
            raise SceneError(f"{path}.body: required for a {self.kind} probe")
        if self.kind == "fluid_force" and self.at is not None:
            raise SceneError(f"{path}.at: a fluid_force probe takes no at (it sums over its body)")
        if self.method != "shepard" and self.kind != "pressure":
            raise SceneError(f"{path}.method: {self.method!r} applies to pressure probes only, not {self.kind}")


@dataclass(frozen=True)
class DampingZone:
    """A band of the domain where the fluid's velocity is relaxed to rest: an absorbing end of a tank, so that
    waves leave the scene as they would leave for open water instead of reflecting from a wall."""
    start: Vec2 = req("a point on the band's inner edge, where the damping is 0 (the edge is the line through it "
                      "normal to end - start)", "m")
    end: Vec2 = req("a point on the band's outer edge, where the damping reaches rate; beyond that edge it stays at "
                    "rate", "m")
    rate: float = req("the largest damping rate sigma: each fluid step multiplies a fluid particle's velocity by "
                      "exp(-sigma dt), sigma = rate s^2 with s the particle's distance past the inner edge over "
                      "|end - start| (at most 1); zones that overlap add their sigma", "1/s", positive)

    def validate(self, path):
        if math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1]) == 0.0:
            raise SceneError(f"{path}.end = {list(self.end)}: equals start; the band needs a width (end - start "
                             f"points from its inner edge out)")


RENDER_FIELDS = ("auto", "pressure", "velocity", "particle_class", "sigma_xx", "sigma_yy", "von_mises",
                 "displacement", "uy")


@dataclass(frozen=True)
class OutputConfig:
    every: float = opt(0.01, "interval between frames / states / probe-plot samples", "s", positive)
    probe_every: Optional[float] = opt(None, "interval between probes.csv rows (default: every fluid step; "
                                       "solid-only scenes: every/20)", "s", positive)
    frames: bool = opt(True, "write frames/NNNNN.png")
    video: bool = opt(True, "assemble video.mp4 while the run goes")
    states: bool = opt(False, "write states/NNNNN.npz (particle snapshots, for `taichi-fsi render`)")
    vtk: bool = opt(False, "write vtk/NNNNN.vtm per frame (blocks fluid, wall and one per solid body: point clouds "
                    "carrying every particle field) and vtk/particles.vtm.series; open the series in ParaView (File > "
                    "Open) to get the run as one time-dependent dataset (taichi_fsi/vtk_output.py)")
    snapshots: List[float] = opt([], "times of named snapshot PNGs (snapshots/t_<time>.png)", "s")
    field: str = opt("auto", "colour field of frames", choices=RENDER_FIELDS)
    fps: int = opt(25, "video frame rate", "1/s", at_least_one)
    image_width: int = opt(960, "frame width in pixels", "px", at_least_one)


@dataclass(frozen=True)
class StabilityConfig:
    energy_growth: float = opt(10.0, "stop when total energy exceeds this factor times its running maximum scale", "", positive)
    check_every: int = opt(1, "steps between stability checks", "", at_least_one)
    wall_penetration: str = opt("warn", "a fluid particle through a wall's first particle row (in the lattice cell of a "
                                "wall particle whose eight lattice neighbours are wall particles, or within dx / 4 of any "
                                "wall particle): warn = the first one goes to summary.json `warnings` and stderr, "
                                "`wall_penetration_checks` counts the checks that found one, and the run goes on; stop = "
                                "the run stops as unstable; off = not checked", choices=("warn", "stop", "off"))
    particle_energy: str = opt("warn", "a fluid particle whose specific mechanical energy 0.5 v^2 - g . x (potential from "
                               "the lowest fluid particle at the start) exceeds particle_energy_factor times the start's "
                               "largest (a solid particle's initial 0.5 v^2 included): warn = the first one goes to "
                               "summary.json `warnings` and stderr, `particle_energy_checks` counts the checks that found "
                               "one, and the run goes on; stop = the run stops as unstable; off = not checked. Skipped "
                               "when the start has no energy to scale by (no gravity, nothing moving)",
                               choices=("warn", "stop", "off"))
    particle_energy_factor: float = opt(25.0, "the bound of particle_energy, in units of the start's largest specific "
                                        "energy (summary.json `particle_energy_max_ratio` is the largest ratio seen)",
                                        "", positive)


@dataclass(frozen=True)
class SceneConfig:
    name: str = req("scene name; default output folder renders/<name>/")
    domain: Domain = req("simulation domain")
    resolution: Resolution = req("particle resolution")
    time: TimeConfig = req("time stepping")
    description: str = opt("", "free text")
    benchmark: str = opt("none", "which benchmark's metrics and figures the run computes (taichi_fsi/benchmarks/)",
                         choices=("none", "oscillating_plate", "hydrostatic", "dam_break", "dam_break_lobovsky",
                                  "elastic_gate", "elastic_baffle", "wave_maker", "standing_wave",
                                  "floating_block", "sinking_block", "hydrostatic_plate"))
    gravity: Vec2 = opt([0.0, -9.81], "gravitational acceleration", "m/s^2")
    fluids: Dict[str, FluidBlock] = opt({}, "named fluid blocks; absent or empty: no fluid fields or kernels")
    walls: Dict[str, WallBlock] = opt({}, "named fixed-wall blocks")
    solids: Dict[str, SolidBlock] = opt({}, "named elastic bodies; absent or empty: no solid fields or kernels")
    fluid_solver: FluidSolverConfig = opt(None, "ISPH solver options")
    shifting: ShiftingConfig = opt(None, "particle shifting")
    solid_solver: SolidSolverConfig = opt(None, "TLSPH solver options")
    damping_zones: Dict[str, DampingZone] = opt({}, "named bands where the fluid's velocity is relaxed to rest "
                                                "(absorbing tank ends; frames and sheets draw them as pale blue bands); absent "
                                                "or empty: no damping")
    probes: Dict[str, Probe] = opt({}, "named probes written to probes.csv")
    output: OutputConfig = opt(None, "output files")
    stability: StabilityConfig = opt(None, "run-time stability checks")

    def validate(self, path):
        """The rules between a body's keys and the resolution: one fluid density; each clamp piece holds a
        particle of its body's lattice, and a mirror clamp's pieces each lie against one face of the body
        with an image for every particle near that face (geometry.mirror_partners)."""
        if self.damping_zones and not self.fluids:
            raise SceneError(f"damping_zones.{next(iter(self.damping_zones))}: the scene has no fluid to damp")
        densities = [(n, b.density) for n, b in self.fluids.items()]
        for n, rho in densities[1:]:
            if rho != densities[0][1]:
                raise SceneError(f"fluids.{n}.density = {rho:g}: differs from fluids.{densities[0][0]}.density = "
                                 f"{densities[0][1]:g}; the fluid solver has one density (the pressure solve and "
                                 f"gradient divide by one rho): give every fluid block the same density")
        from ..geometry import clamp_piece_points, mirror_partners, solid_layout  # geometry reads this package
        for n, s in self.solids.items():
            if s.clamp is None:
                continue
            for k, c in enumerate(s.clamp.shapes()):
                if not len(clamp_piece_points(s.shape.bounds().min, c, self.solid_dx)):
                    where = f"solids.{n}.clamp" + (f".pieces[{k}]" if s.clamp.pieces is not None else "")
                    raise SceneError(f"{where}.{c.kind}: holds no point of the body's lattice at resolution.solid_dx "
                                     f"= {self.solid_dx:g}; make it larger than the spacing")
        if any(s.clamp is not None and s.clamp_condition == "mirror" for s in self.solids.values()):
            lay = solid_layout(self)
            mirror_partners(self, lay.x, lay.block, lay.extra["clamped"], error=SceneError)

    # ---- derived quantities ----
    @property
    def dx(self) -> float:
        return self.resolution.dx

    @property
    def h(self) -> float:
        r = self.resolution
        return r.h if r.h is not None else r.h_factor * r.dx

    @property
    def solid_dx(self) -> float:
        r = self.resolution
        return r.solid_dx if r.solid_dx is not None else r.dx

    @property
    def solid_h(self) -> float:
        """The solid's smoothing length: h scaled by solid_dx / dx (the same kernel-to-spacing ratio)."""
        return self.h * self.solid_dx / self.dx

    @property
    def has_fluid(self) -> bool:
        return bool(self.fluids)

    @property
    def has_solid(self) -> bool:
        return bool(self.solids)

