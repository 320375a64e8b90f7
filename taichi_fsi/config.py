"""Scene configuration: YAML -> validated, frozen, typed dataclasses.

This is the only module that reads YAML. Every scene key is declared here once, with its meaning,
unit and default (``doc`` metadata); ``docs/scene_keys.md`` is generated from these declarations
(``python -m taichi_fsi.config > docs/scene_keys.md``) and a test checks it is up to date.

Loading is two-phase:

1. ``load_raw(path)`` reads the YAML mapping and ``apply_overrides(raw, ["a.b=1", ...])`` applies
   ``--set`` overrides (values parsed as YAML).
2. ``build_scene(raw)`` converts the mapping into :class:`SceneConfig`, rejecting unknown keys (with a
   did-you-mean), wrong types and out-of-range values, then runs the cross-checks (bodies inside the
   domain, no overlapping bodies, probes naming existing bodies).

Every failure raises :class:`SceneError` whose message names the key path, the value and the rule.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import sys
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

import yaml


class SceneError(ValueError):
    """A scene file or override that cannot be run. The message names key path, value and rule."""


Vec2 = Tuple[float, float]


def _doc(text: str, unit: str = "", check=None, choices: Optional[Tuple[str, ...]] = None):
    return {"doc": text, "unit": unit, "check": check, "choices": choices}


def opt(default, text: str, unit: str = "", check=None, choices=None):
    """A key with a default."""
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda d=default: type(d)(d), metadata=_doc(text, unit, check, choices))
    return field(default=default, metadata=_doc(text, unit, check, choices))


def req(text: str, unit: str = "", check=None, choices=None):
    """A required key."""
    return field(metadata=_doc(text, unit, check, choices))


# ---- value rules -------------------------------------------------------------------------------
def positive(v):
    return None if v > 0 else "must be > 0"


def nonnegative(v):
    return None if v >= 0 else "must be >= 0"


def cfl_range(v):
    return None if 0 < v <= 1 else "must be in (0, 1]"


def poisson_range(v):
    return None if -1 < v < 0.5 else "must be in (-1, 0.5)"


def jitter_range(v):
    return None if 0 <= v < 0.5 else "must be in [0, 0.5) (a fraction of dx: 0.5 or more lets neighbours swap or meet)"


def unit_interval_open(v):
    return None if 0 < v < 1 else "must be in (0, 1)"


def at_least_one(v):
    return None if v >= 1 else "must be >= 1"


# ---- schema ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Box:
    """An axis-aligned rectangle given by two corners."""
    min: Vec2 = req("lower-left corner", "m")
    max: Vec2 = req("upper-right corner", "m")

    def validate(self, path):
        for i, ax in enumerate("xy"):
            if not self.max[i] > self.min[i]:
                raise SceneError(f"{path}: max.{ax} = {self.max[i]} must be > min.{ax} = {self.min[i]}")


@dataclass(frozen=True)
class Shape:
    """Exactly one of the shape kinds."""
    _one_of = True
    box: Optional[Box] = opt(None, "filled rectangle: particles at lattice points min + (i + 1/2) dx")
    box_outline: Optional[Box] = opt(
        None, "a tank: the rectangle gives the inner faces; wall layers are placed outside them (walls only)")

    @property
    def kind(self) -> str:
        return "box" if self.box is not None else "box_outline"

    @property
    def rect(self) -> Box:
        return self.box if self.box is not None else self.box_outline


@dataclass(frozen=True)
class Domain:
    min: Vec2 = req("lower-left corner of the simulation domain; particles leaving it stop the run", "m")
    max: Vec2 = req("upper-right corner of the simulation domain", "m")

    def validate(self, path):
        Box.validate(self, path)


@dataclass(frozen=True)
class Resolution:
    dx: float = req("initial particle spacing", "m", positive)
    h_factor: float = opt(1.2, "smoothing length h = h_factor * dx (METHOD.md section 1: 1.2)", "", positive)
    h: Optional[float] = opt(None, "smoothing length; overrides h_factor when set", "m", positive)
    solid_dx: Optional[float] = opt(None, "particle spacing of the solid bodies (default: dx). A thin body needs 4 or more "
                                    "particles through its thickness to bend like a plate (2 rows are 16 % soft or 22 % "
                                    "stiff in period, docs/fluid.md); a finer solid than fluid keeps the fluid cheap. The "
                                    "solid's smoothing length scales with it; in the fluid's pressure solve each solid "
                                    "particle counts with its own volume solid_dx^2. Not coarser than dx when there is fluid",
                                    "m", positive)


@dataclass(frozen=True)
class TimeConfig:
    end: float = req("simulated end time", "s", positive)
    cfl: float = opt(0.2, "fluid Courant number Cr in dt_F = Cr h / U_max", "", cfl_range)
    viscous_cfl: float = opt(0.125, "viscous limit dt <= viscous_cfl h^2 / nu", "", cfl_range)
    force_cfl: float = opt(0.25, "acceleration limit dt <= force_cfl sqrt(h / a_max), a_max the largest fluid "
                           "velocity change per unit time of the last step (Monaghan's force condition; at an impact "
                           "the pressure impulse otherwise carries a particle past the wall guard in one step; 0: off)",
                           "", nonnegative)
    dt: Optional[float] = opt(None, "fixed fluid time step (tests and studies); unset: from the CFL and viscous limits", "s", positive)
    dt_max: Optional[float] = opt(None, "upper bound on the adaptive fluid step (unset: none; the CFL step already uses U_max >= the free-fall speed sqrt(2 g H))", "s", positive)


@dataclass(frozen=True)
class FluidBlock:
    shape: Shape = req("region filled with fluid particles (box)")
    density: float = opt(1000.0, "reference density rho", "kg/m^3", positive)
    dynamic_viscosity: float = opt(1.0e-3, "dynamic viscosity mu (nu = mu / rho)", "Pa s", nonnegative)
    initial_pressure: str = opt("hydrostatic", "initial pressure: hydrostatic (rho g depth below the block top) or zero",
                                choices=("hydrostatic", "zero"))
    jitter: float = opt(0.0, "a disordered start: each particle moved by a uniform random amount in [-jitter, jitter] dx "
                        "on each axis (seeded by jitter_seed; below 0.5 each particle stays inside its own lattice "
                        "cell). 0 keeps the lattice. For the shifting ablation: on an undisturbed lattice "
                        "there is nothing for shifting to repair (docs/shifting.md)", "dx", jitter_range)
    jitter_seed: int = opt(0, "seed of the jitter's random generator (the same seed, the same start)")


@dataclass(frozen=True)
class WallBlock:
    shape: Shape = req("box_outline (a tank, layers outside the inner faces) or box (a rigid block)")
    open_top: bool = opt(False, "box_outline only: leave the top face open")
    layers: int = opt(3, "number of wall particle layers (3 fill the 2h = 2.4 dx support)", "", at_least_one)
    velocity: Vec2 = opt([0.0, 0.0], "prescribed wall velocity seen by the pressure solve and viscosity (the wall does not move)", "m/s")


@dataclass(frozen=True)
class Material:
    """Linear elastic, plane strain. Give density, poisson and one of youngs_modulus / bulk_modulus."""
    density: float = req("reference density rho0", "kg/m^3", positive)
    poisson: float = req("Poisson ratio nu", "", poisson_range)
    youngs_modulus: Optional[float] = opt(None, "Young's modulus E", "Pa", positive)
    bulk_modulus: Optional[float] = opt(None, "bulk modulus K; E = 3 K (1 - 2 nu)", "Pa", positive)
    model: str = opt("hooke_almansi", "hooke_almansi: Cauchy stress by Hooke's law on the Euler-Almansi strain "
                     "(METHOD.md 4, eqs. [35-39]); saint_venant_kirchhoff: second Piola-Kirchhoff stress by Hooke's "
                     "law on the Green-Lagrange strain (hyperelastic: the same law to first order in the strain, "
                     "with an exact stored energy)", choices=("hooke_almansi", "saint_venant_kirchhoff"))

    def validate(self, path):
        if (self.youngs_modulus is None) == (self.bulk_modulus is None):
            raise SceneError(f"{path}: give exactly one of youngs_modulus, bulk_modulus "
                             f"(got youngs_modulus={self.youngs_modulus}, bulk_modulus={self.bulk_modulus})")

    @property
    def E(self) -> float:
        if self.youngs_modulus is not None:
            return self.youngs_modulus
        return 3.0 * self.bulk_modulus * (1.0 - 2.0 * self.poisson)

    @property
    def K(self) -> float:
        if self.bulk_modulus is not None:
            return self.bulk_modulus
        return self.youngs_modulus / (3.0 * (1.0 - 2.0 * self.poisson))

    @property
    def lame_lambda(self) -> float:
        nu = self.poisson
        return self.E * nu / ((1 + nu) * (1 - 2 * nu))

    @property
    def shear_modulus(self) -> float:
        return self.E / (2 * (1 + self.poisson))

    @property
    def sound_speed(self) -> float:
        """c0 = sqrt(K / rho0), the paper's (and Gray et al.'s) solid sound speed."""
        return self.sound_speed_at(self.density)

    @property
    def p_wave_speed(self) -> float:
        """Plane-strain P-wave speed sqrt((lambda + 2 mu) / rho0): the fastest signal, for the time step."""
        return self.p_wave_speed_at(self.density)

    def sound_speed_at(self, rho: float) -> float:
        """c0 of this material's moduli at density rho (a body's particle density, SolidBlock.particle_density)."""
        return math.sqrt(self.K / rho)

    def p_wave_speed_at(self, rho: float) -> float:
        return math.sqrt((self.lame_lambda + 2 * self.shear_modulus) / rho)


@dataclass(frozen=True)
class CantileverMode:
    kL: float = opt(1.875, "mode wavenumber times length (1.875: first cantilever mode)", "", positive)
    V0: float = opt(0.01, "tip velocity over c0", "", None)
    length: Optional[float] = opt(None, "beam length L (default: the solid shape's length in x)", "m", positive)


@dataclass(frozen=True)
class UniformVelocity:
    value: Vec2 = req("initial velocity of every non-clamped particle", "m/s")


@dataclass(frozen=True)
class NoVelocity:
    pass


@dataclass(frozen=True)
class InitialVelocity:
    _one_of = True
    none: Optional[NoVelocity] = opt(None, "at rest")
    uniform: Optional[UniformVelocity] = opt(None, "uniform velocity")
    cantilever_mode: Optional[CantileverMode] = opt(
        None, "v_y(x) = V0 c0 f(x)/f(L) of the clamped-free mode (METHOD.md section 6); x from the clamp face")

    @property
    def kind(self) -> str:
        for f in dataclasses.fields(self):
            if getattr(self, f.name) is not None:
                return f.name
        return "none"


@dataclass(frozen=True)
class SolidBlock:
    shape: Shape = req("region of the elastic body (box)")
    material: Material = req("elastic material")
    clamp: Optional[Shape] = opt(None, "extra particles (box) held at U = 0; may lie inside a wall, whose particles there give way")
    initial_velocity: Optional[InitialVelocity] = opt(None, "initial velocity field (default: at rest)")
    damping: float = opt(0.0, "Rayleigh mass-proportional damping xi, eq. [45]", "1/s", nonnegative)
    clamp_condition: str = opt("fixed", "fixed: clamp particles keep U = 0 and carry stress (METHOD.md 4); mirror: they "
                               "are ghosts of the body particles mirrored across the clamp face, U_ghost = -U_mirror "
                               "(U = 0 on the face itself, second order; stress-free ghosts, the force stays the exact "
                               "derivative of the body's strain energy). The clamp box must touch one face of the shape",
                               choices=("fixed", "mirror"))
    mass: str = opt("shape", "shape: the body's particles carry the mass of its box, density x box area, shared "
                    "equally (each particle's density is scaled by box area / (particles x solid_dx^2)); a box that "
                    "is no multiple of solid_dx keeps its mass: the 79 x 5 mm gate on a 2 mm lattice is 2 x 39 "
                    "particles, 3.12e-4 m^2 of lattice against 3.95e-4 m^2 of gate, so each particle weighs 1.266 "
                    "times density x solid_dx^2 (with the lattice's 79 % of the mass it peaked at 0.103 s and fell "
                    "away from the experiment early; docs/fluid.md, session 9). lattice: each particle weighs "
                    "density x solid_dx^2 (the box's mass minus the strips its lattice leaves out, or plus the part "
                    "it overhangs). The moduli are the material's either way, so the body's stiffness is its "
                    "lattice's; its wave speeds follow the particle density",
                    choices=("shape", "lattice"))

    def particle_density(self, solid_dx: float) -> float:
        """Density rho0 each particle of this body carries (see ``mass``); the solid solver, its time step
        and the coupling's load all use it."""
        if self.mass == "lattice":
            return self.material.density
        b = self.shape.box
        ratio = 1.0
        for k in range(2):
            length = b.max[k] - b.min[k]
            ratio *= length / (lattice_count(length, solid_dx) * solid_dx)
        if abs(ratio - 1.0) < 1e-9:  # a box that is a multiple of solid_dx: exactly the material's density
            ratio = 1.0
        return self.material.density * ratio


def lattice_count(length: float, dx: float) -> int:
    """Number of points min + (i + 1/2) dx strictly inside an interval of this length."""
    return max(0, int(math.ceil(length / dx - 0.5 - 1e-9)))


@dataclass(frozen=True)
class PCGConfig:
    tol: float = opt(1.0e-6, "relative residual tolerance |r| / |b|", "", positive)
    max_iter: int = opt(1000, "iteration cap; reaching it without converging is reported (summary pcg.not_converged)", "", at_least_one)
    preconditioner: str = opt("jacobi", "preconditioner: jacobi (METHOD.md 2), two_level (Jacobi plus an exact "
                              "coarse correction on the neighbour grid's cells, taichi_fsi/coarse.py: several times "
                              "fewer iterations), none", choices=("jacobi", "two_level", "none"))
    warm_start: bool = opt(True, "start from the previous step's pressure")


@dataclass(frozen=True)
class FreeSurfaceConfig:
    threshold: float = opt(1.4, "div r below which a particle is free surface (P = 0), eq. [21]", "", positive)
    blend_width: float = opt(0.2, "width of the smooth blend above the threshold (alpha goes 0 -> 1 over it)", "", nonnegative)
    blend: str = opt("scale", "how the blend band enters the PPE: scale (solve the band like interior particles, then "
                     "multiply their pressure by alpha; the default, with which the coupled benchmarks were measured) "
                     "or row (Skillen's row blend alpha * Poisson row + (1 - alpha) * (P = 0 row), METHOD.md's 'row "
                     "times alpha' kept SPD: an extra diagonal (1 - alpha) / alpha, so P goes to 0 continuously as a "
                     "particle nears the surface class; scale jumps there by ~14 % under the particle. The dam break "
                     "uses row (started 0.001 dx off its lattice, 7 of 8 runs reached 0.6 s with it, 5 of 8 with "
                     "scale, 2 of which blew up at the impact), and so does the elastic gate (with the gate's real mass "
                     "and scale it blew up at 0.153 s); the other scenes keep scale (the still tank had a "
                     "5 s transient with row, the baffle's first peak left the published spread by 0.2 mm; "
                     "docs/fluid.md sessions 5, 8 and 9)",
                     choices=("scale", "row"))
    ghost_extension: bool = opt(True, "PPE rows next to free-surface particles get the missing kernel support as ghost "
                                "neighbours holding the linear extension through P = 0 (an extra SPD diagonal 2 (w_full - w_a)); "
                                "without it the truncated Laplacian over-predicts the pressure under the surface row")


@dataclass(frozen=True)
class TurbulenceConfig:
    model: str = opt("none", "sub-particle-scale turbulence model, eq. [3]", choices=("none", "smagorinsky"))
    z: float = opt(0.15, "Smagorinsky constant (0.1 .. 0.25), length scale D = h", "", positive)


@dataclass(frozen=True)
class FluidSolverConfig:
    kernel_correction: bool = opt(True, "Oger kernel-gradient correction in div u* and the free-surface normal (eqs. [13, 14])")
    pcg: PCGConfig = opt(None, "pressure Poisson solve")
    free_surface: FreeSurfaceConfig = opt(None, "free-surface detection and blend")
    turbulence: TurbulenceConfig = opt(None, "turbulence model")
    pressure_gradient: str = opt("symmetric", "pressure gradient in the correction: symmetric (eqs. [8, 10], momentum-conserving, "
                                 "repulsive), corrected_difference (eqs. [7, 13], exact for linear P, also in truncated "
                                 "support), or hybrid (corrected difference on free-surface particles and their neighbours, "
                                 "symmetric elsewhere), or difference (eq. [7] uncorrected, Lind et al. 2012: no P_a sum grad W "
                                 "self term, so the projection does not over-correct a disordered region; needs shifting)",
                                 "; weighted: sum_b V (P_b + (kappa - 1) P_a) grad W_ab, kappa = gradient_kappa "
                                 "(2: symmetric, 0: difference)",
                                 choices=("symmetric", "hybrid", "corrected_difference", "difference", "weighted"))
    gradient_kappa: float = opt(1.0, "weight kappa of the P_a sum_b V grad W_ab self term of the weighted pressure gradient "
                                "(1: the plain neighbour sum, half the symmetric form's self term: repulsive, and the "
                                "projection's divergence map keeps its eigenvalues above -1, see docs/fluid.md)", "", None)
    wall_pressure: str = opt("solve", "wall pressure in the fluid's gradient: solve (the PPE's own wall unknowns), adami "
                             "(re-extrapolated from the fluid with the hydrostatic term, Adami et al. 2012, never below the "
                             "solved value; experimental: fixes the floor row of a still tank but went unstable in the dam "
                             "break) or adami_strict (the extrapolation alone, clamped at 0: hydrostatic walls exactly, also "
                             "next to the water line, where the solved value of a wall column away from the water is "
                             "~0.6 rho g dx too high and drives a circulation; with pressure_gradient: corrected_difference "
                             "it holds the still tank, docs/fluid.md)",
                             choices=("solve", "adami", "adami_strict"))
    density_invariance: float = opt(0.0, "relaxed density-invariance term gamma (Asai et al. 2012) added to the PPE source of "
                                    "interior particles: gamma rho (sigma - sigma0) / (sigma0 dt^2), sigma = sum V W; 0 = off "
                                    "(METHOD.md's pure velocity-divergence PPE)", "", nonnegative)
    contact_distance: float = opt(0.75, "no-penetration guard: a fluid particle closer than this (in dx) to a boundary "
                                  "particle loses the velocity component towards it (0: off)", "dx", nonnegative)
    dry_boundary: str = opt("dirichlet", "a wall / solid particle whose fluid neighbours are mostly free surface (dry: at "
                            "or above the water line, or touched only by spray): dirichlet = P = 0, out of the unknowns; "
                            "unknown = kept in the solve (its row then sees only its few fluid neighbours, and its "
                            "pressure b/diag spikes: a spray particle next to it was shot off at 10-30 m/s in the dam break)",
                            choices=("dirichlet", "unknown"))
    wet_fill: float = opt(2.5, "a wall / solid particle whose fluid kernel sum sum_b W reaches this multiple of a "
                          "submerged wall particle's (the lattice's half space) is wet whatever its fluid neighbours' classes: "
                          "water packed into a corner is not a contact line (0 = off). The baffle's upstream foot can trap "
                          "itself: its fluid free surface because its walls are dry, its walls dry because its fluid is free "
                          "surface, and at P = 0 under ~3 kPa of water the fluid packed in to 2.6-3.9 times the submerged value "
                          "until a solid particle there left at 21 m/s (one baffle start in four without it). The default 2.5 "
                          "acts on that packing only: every start of the baffle (four) and of the gate (three) runs through with "
                          "it, the dam break's impact spike falls from 451 to 42 kPa with the same front, the still tank is "
                          "unchanged. 1.5 is abrupt (a packed pocket switched to an interior unknown in one step threw one gate "
                          "start open to 63 mm; docs/fluid.md, sessions 10 and 11). A submerged wall reads ~1.0-1.1, one at a "
                          "contact line less", "", nonnegative)
    negative_pressure: str = opt("keep", "what happens to a negative solved pressure: keep (METHOD.md) or clip (P = max(P, 0) "
                                 "before the pressure gradient and the load on the solid: water carries no tension, and "
                                 "the period-2 flip-flop of particles squeezed between two boundaries (the gate's tip and "
                                 "the floor: +/- 20, 30, 50 kPa on alternate steps) loses its negative half)",
                                 choices=("keep", "clip"))
    boundary_regularization: float = opt(1.0e-3, "relative diagonal added to wall rows of the PPE so that a "
                                         "fluid-wall pocket with no free-surface particle stays non-singular", "", nonnegative)


@dataclass(frozen=True)
class ShiftingConfig:
    scheme: str = opt("paper", "particle shifting: paper (METHOD.md 3), fickian (Lind et al. 2012), none",
                      choices=("paper", "fickian", "none"))
    eps: float = opt(0.15, "shifting coefficient eps in Dr = eps dr (0.1 .. 0.2)", "", positive)
    max_shift: float = opt(0.2, "cap on |Dr| in units of h", "", positive)
    fickian_D: float = opt(0.5, "fickian: diffusion coefficient D in units of h^2, eq. dr = -D grad C", "", positive)
    dry_walls: str = opt("wall", "boundary particles the fluid solve marks dry (at or above the water line): wall = counted "
                         "like any boundary particle in the shift's div r, normals, dr and gradients (the default, as "
                         "METHOD.md 3 reads: all neighbours; a contact-line particle the pressure solve holds at P = 0 "
                         "can then be near surface here and get a shift along its normal: the still tank's contact "
                         "lines go at ~1.6 s); air = left out, as the fluid solve leaves them out, so both agree on "
                         "which particles are free surface (the still tank with shifting paper then holds 5 s, but the "
                         "elastic gate blew up at 0.22 s: docs/shifting.md); pair it with wall_guard", "",
                         choices=("wall", "air"))
    wall_guard: float = opt(0.0, "a shift may bring a fluid particle no closer than this (in dx) to any boundary "
                            "particle: the part of the shift beyond it is removed, neighbour by neighbour (0: off, the "
                            "default). With dry_walls: air nothing else keeps a shift out of a dry corner (water pressed "
                            "into a corner at 5 g is shifted into the wall row and thrown out); the still tank scene uses 1.1 "
                            "(just over the resting gap of 1 dx: 0.8 holds too, with more pressure noise, docs/shifting.md)",
                            "dx", nonnegative)


@dataclass(frozen=True)
class ArtificialViscosity:
    alpha: float = opt(1.0, "Monaghan alpha_Pi (linear term), eqs. [41-43]", "", nonnegative)
    beta: float = opt(0.0, "Monaghan beta_Pi (quadratic term)", "", nonnegative)


@dataclass(frozen=True)
class SolidSolverConfig:
    dt_safety: float = opt(0.3, "solid step dt_S = dt_safety * h / c_p (c_p the plane-strain P-wave speed)", "", cfl_range)
    substeps: str = opt("auto", "solid sub-steps per fluid step: auto (from dt_safety), paper (fixed dt_S = 0.01 dt_F), or an integer",
                        check=lambda v: None if (v in ("auto", "paper") or str(v).isdigit() and int(v) >= 1)
                        else "must be auto, paper or a positive integer")
    artificial_viscosity: ArtificialViscosity = opt(None, "Monaghan artificial viscosity")
    kernel_correction: bool = opt(True, "reference-configuration gradient correction matrix L0")
    gradient_order: int = opt(2, "completeness of the corrected reference gradient: 1 = L0 grad0 W (exact for linear "
                              "fields, METHOD.md 4); 2 = also exact for quadratic fields (moving least squares with "
                              "the same weights; equal to 1 in a full support, fixes the bending strain at free "
                              "surfaces). Needs kernel_correction", "",
                              lambda v: None if v in (1, 2) else "must be 1 or 2")


@dataclass(frozen=True)
class CouplingConfig:
    pressure_load: str = opt("eq47", "fluid load on the solid: eq47 (symmetric pressure gradient of eq. [47])",
                             choices=("eq47",))
    load_neighbours: str = opt("fluid", "neighbours in the eq. [47] load sum: fluid (fluid-solid pairs only: the pressure acts "
                               "on the wetted surface, each pair's force equal and opposite) or fluid_and_solid (METHOD.md's "
                               "literal fluid U solid: adds solid-solid pair terms that cancel per body but load the wet "
                               "layer against the dry interior, which makes the surface particles ring)",
                               choices=("fluid", "fluid_and_solid"))
    ppe_solid: str = opt("prescribed", "how the pressure solve sees a solid particle: prescribed (METHOD.md 5, the default: a moving "
                         "wall at its step-start velocity; the water's added mass answers the solid one step late, which "
                         "is why the load is relaxed, `relaxation`) or mobile (each wetted solid particle also moves with "
                         "the pressure's change over the step as a free particle of its own mass, dv_s = -(dt/rho_s) "
                         "sum_k V_k (p_k - p_k_old) grad W_sk: the added mass enters the solve, which stays symmetric "
                         "positive definite, and a light body holds under the unrelaxed load; see coupling.py)",
                         choices=("prescribed", "mobile"))
    relaxation: float = opt(0.1, "under-relaxation omega of the fluid load on the solid, f = omega f_new + (1 - omega) f_old "
                            "per fluid step (1: plain explicit coupling, unstable for light bodies: added-mass ratio "
                            "m_a/m_s > 1 needs omega < 4/(2 + m_a/m_s))", "", cfl_range)


PROBE_KINDS = ("solid_point", "fluid_front", "pressure", "fluid_max_speed", "water_level", "fluid_force")
PRESSURE_PROBE_METHODS = ("shepard", "wall_extrapolated")  # FluidSolver.pressure_at codes 0, 1


@dataclass(frozen=True)
class Probe:
    kind: str = req("solid_point (columns <name>_ux, <name>_uy), fluid_front (largest fluid x: <name>), "
                    "pressure (kernel-interpolated fluid pressure at `at`: <name>), fluid_max_speed (largest fluid particle "
                    "speed of the last step: <name>), water_level (height of the water column standing at x = at[0] "
                    "above at[1], a wave gauge: <name>), fluid_force (the fluid's net pressure load on a solid body, the "
                    "relaxed eq. [47] load its particles carry over the sub-steps, per unit depth: <name>_fx, <name>_fy "
                    "in N/m)", choices=PROBE_KINDS)
    body: Optional[str] = opt(None, "solid_point, fluid_force: the solid block; fluid_front: the fluid block (default all fluid)")
    at: Optional[Vec2] = opt(None, "solid_point: reference position of the material point (see extrapolate); pressure: sample point; "
                             "water_level: (gauge x, the height it measures from, e.g. the floor)", "m")
    method: str = opt("shepard", "pressure: shepard (kernel sum over fluid and in-solve boundary particles, Shepard-"
                      "normalised) or wall_extrapolated (fluid particles only, each value carried hydrostatically to "
                      "the point, P_f + rho g . (x - x_f), as Adami et al. 2012 set wall pressures: for a sensor on a "
                      "wall face, where the boundary particles hold solver values, not the fluid's pressure)",
                      choices=PRESSURE_PROBE_METHODS)
    extrapolate: bool = opt(True, "solid_point: read the displacement of the material point at, carried from the "
                            "particle nearest it by that particle's deformation gradient, U_a + (F_a - I)(at - X_a) "
                            "(exact for an affine deformation; on a body's corner the nearest particle sits half a "
                            "spacing inside); false: the nearest particle's own displacement (before session 11)")

    def validate(self, path):
        if self.kind in ("solid_point", "pressure", "water_level") and self.at is None:
            raise SceneError(f"{path}.at: required for a {self.kind} probe")
        if self.kind in ("solid_point", "fluid_force") and self.body is None:
            raise SceneError(f"{path}.body: required for a {self.kind} probe")
        if self.kind == "fluid_force" and self.at is not None:
            raise SceneError(f"{path}.at: a fluid_force probe takes no at (it sums over its body)")
        if self.method != "shepard" and self.kind != "pressure":
            raise SceneError(f"{path}.method: {self.method!r} applies to pressure probes only, not {self.kind}")
        if not self.extrapolate and self.kind != "solid_point":
            raise SceneError(f"{path}.extrapolate: false applies to solid_point probes only, not {self.kind}")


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
    snapshots: List[float] = opt([], "times of named snapshot PNGs (snapshots/t_<time>.png)", "s")
    field: str = opt("auto", "colour field of frames", choices=RENDER_FIELDS)
    fps: int = opt(25, "video frame rate", "1/s", at_least_one)
    image_width: int = opt(960, "frame width in pixels", "px", at_least_one)


@dataclass(frozen=True)
class StabilityConfig:
    energy_growth: float = opt(10.0, "stop when total energy exceeds this factor times its running maximum scale", "", positive)
    check_every: int = opt(1, "steps between stability checks", "", at_least_one)
    wall_penetration: str = opt("warn", "a fluid particle through a wall's first particle row: in the lattice cell of a "
                                "wall particle behind it (one whose eight lattice neighbours are wall particles), or within "
                                "dx / 4 of any wall particle. Nothing pushes it back and no domain check sees it; brushing "
                                "past the face into the first row's cells, as the run-up along a wall does, is not "
                                "counted. warn = the first one (particle, position, step, time) goes to summary.json `warnings` and stderr, with the count of checks that "
                                "found one (`wall_penetration_checks`), and the run goes on; stop = the run stops as "
                                "unstable; off = not checked", choices=("warn", "stop", "off"))
    particle_energy: str = opt("warn", "a fluid particle whose specific mechanical energy 0.5 v^2 - g . x (v the speed, potential from "
                               "the lowest fluid particle at the start) exceeds particle_energy_factor times the largest "
                               "at the start (a solid particle's initial 0.5 v^2 counts too): one particle is a "
                               "negligible share of the total, so energy_growth cannot see it. warn = the first one "
                               "(particle, position, speed, step, time) goes to summary.json `warnings` and stderr, with "
                               "the count of checks that found one (`particle_energy_checks`; "
                               "`particle_energy_max_ratio` is the largest ratio seen either way), and the run goes on; "
                               "stop = the run stops as unstable; off = not checked. Skipped when the start has no "
                               "energy to scale by (no gravity, nothing moving)", choices=("warn", "stop", "off"))
    particle_energy_factor: float = opt(25.0, "the bound of particle_energy, in units of the start's largest specific "
                                        "energy. The dam break's run-up jet peaks at 6.2 (a particle at 5.4 m/s); in a "
                                        "dam break started 0.001 dx off the lattice, an impact pressure spike of 0.64 MPa "
                                        "shot one at 24.6 m/s (107; docs/fluid.md, session 8)", "", positive)


@dataclass(frozen=True)
class SceneConfig:
    name: str = req("scene name; default output folder renders/<name>/")
    domain: Domain = req("simulation domain")
    resolution: Resolution = req("particle resolution")
    time: TimeConfig = req("time stepping")
    description: str = opt("", "free text")
    benchmark: str = opt("none", "which benchmark's metrics and figures the run computes (taichi_fsi/benchmarks/)",
                         choices=("none", "oscillating_plate", "hydrostatic", "dam_break", "dam_break_lobovsky",
                                  "elastic_gate", "elastic_baffle"))
    gravity: Vec2 = opt([0.0, -9.81], "gravitational acceleration", "m/s^2")
    fluids: Dict[str, FluidBlock] = opt({}, "named fluid blocks; absent or empty: no fluid fields or kernels")
    walls: Dict[str, WallBlock] = opt({}, "named fixed-wall blocks")
    solids: Dict[str, SolidBlock] = opt({}, "named elastic bodies; absent or empty: no solid fields or kernels")
    fluid_solver: FluidSolverConfig = opt(None, "ISPH solver options")
    shifting: ShiftingConfig = opt(None, "particle shifting")
    solid_solver: SolidSolverConfig = opt(None, "TLSPH solver options")
    coupling: CouplingConfig = opt(None, "fluid-structure coupling")
    probes: Dict[str, Probe] = opt({}, "named probes written to probes.csv")
    output: OutputConfig = opt(None, "output files")
    stability: StabilityConfig = opt(None, "run-time stability checks")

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


# ---- generic conversion --------------------------------------------------------------------------
_HINTS: Dict[type, Dict[str, Any]] = {}


def _hints(cls):
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    return _HINTS[cls]


def _fmt(v) -> str:
    s = repr(v) if isinstance(v, str) else str(v)
    return s if len(s) < 80 else s[:77] + "..."


def _is_dataclass_type(tp) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def _convert(tp, value, path: str):
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is typing.Union:  # Optional[X]
        inner = [a for a in args if a is not type(None)][0]
        if value is None:
            return None
        return _convert(inner, value, path)
    if _is_dataclass_type(tp):
        return _build(tp, value, path)
    if tp is float:
        if isinstance(value, str):  # PyYAML (YAML 1.1) reads 3.25e6 as a string
            try:
                value = float(value)
            except ValueError:
                raise SceneError(f"{path} = {_fmt(value)}: must be a number") from None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SceneError(f"{path} = {_fmt(value)}: must be a number")
        if not math.isfinite(value):
            raise SceneError(f"{path} = {_fmt(value)}: must be finite")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SceneError(f"{path} = {_fmt(value)}: must be an integer")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise SceneError(f"{path} = {_fmt(value)}: must be true or false")
        return value
    if tp is str:
        if isinstance(value, bool) or not isinstance(value, (str, int)):
            raise SceneError(f"{path} = {_fmt(value)}: must be a string")
        return str(value)
    if origin is tuple:  # Vec2
        if not isinstance(value, (list, tuple)) or len(value) != len(args):
            raise SceneError(f"{path} = {_fmt(value)}: must be a list of {len(args)} numbers [x, y]")
        return tuple(_convert(a, v, f"{path}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    if origin is list:
        if not isinstance(value, (list, tuple)):
            raise SceneError(f"{path} = {_fmt(value)}: must be a list")
        return tuple(_convert(args[0], v, f"{path}[{i}]") for i, v in enumerate(value))
    if origin is dict:
        if value is None:
            return {}
        if not isinstance(value, dict):
            raise SceneError(f"{path} = {_fmt(value)}: must be a mapping of name -> block")
        out = {}
        for k, v in value.items():
            if not isinstance(k, str) or not k.isidentifier():
                raise SceneError(f"{path}.{k}: block names must be identifiers (letters, digits, _)")
            out[k] = _convert(args[1], v, f"{path}.{k}")
        return out
    raise TypeError(f"unsupported schema type {tp!r} at {path}")  # programming error


def _build(cls, value, path: str):
    if value is None:
        value = {}
    if not isinstance(value, dict):
        raise SceneError(f"{path} = {_fmt(value)}: must be a mapping with keys "
                         f"{', '.join(f.name for f in dataclasses.fields(cls))}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in value:
        if key not in fields:
            close = difflib.get_close_matches(str(key), list(fields), n=1, cutoff=0.6)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            where = f"{path}.{key}" if path else str(key)
            raise SceneError(f"{where}: unknown key{hint}; allowed: {', '.join(fields)}")
    hints = _hints(cls)
    kwargs = {}
    for name, f in fields.items():
        p = f"{path}.{name}" if path else name
        tp = hints[name]
        if name in value:
            v = _convert(tp, value[name], p)
        elif f.default is not dataclasses.MISSING:
            v = f.default
            if v is None and _is_dataclass_type(tp) and not getattr(cls, "_one_of", False):
                v = _build(tp, {}, p)  # nested section with all defaults
        elif f.default_factory is not dataclasses.MISSING:
            v = _convert(tp, f.default_factory(), p)
        else:
            raise SceneError(f"{p}: required key is missing ({f.metadata.get('doc', '')})")
        meta = f.metadata
        if v is not None and meta.get("choices") and v not in meta["choices"]:
            raise SceneError(f"{p} = {_fmt(v)}: must be one of {', '.join(meta['choices'])}")
        if v is not None and meta.get("check") is not None:
            err = meta["check"](v)
            if err:
                raise SceneError(f"{p} = {_fmt(v)}: {err}")
        kwargs[name] = v
    if getattr(cls, "_one_of", False):
        given = [k for k in fields if k in value]
        if len(given) != 1:
            raise SceneError(f"{path}: give exactly one of {', '.join(fields)} (got {', '.join(given) or 'none'})")
        if value[given[0]] is None:
            kwargs[given[0]] = _build(typing.get_args(hints[given[0]])[0], {}, f"{path}.{given[0]}")
    obj = cls(**kwargs)
    if hasattr(obj, "validate"):
        obj.validate(path)
    return obj


# ---- loading and overrides ---------------------------------------------------------------------
def load_raw(path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise SceneError(f"scene file {str(path)!r}: not found")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise SceneError(f"scene file {str(path)!r}: invalid YAML: {e}".replace("\n", " ")) from None
    if not isinstance(raw, dict):
        raise SceneError(f"scene file {str(path)!r}: must be a YAML mapping at the top level")
    return raw


def apply_overrides(raw: dict, overrides) -> dict:
    """Apply ``key.path=value`` overrides (value parsed as YAML) to a copy of ``raw``.

    ``overrides`` is a list of ``"k=v"`` strings or a mapping ``{"k.path": value}``.
    """
    import copy
    out = copy.deepcopy(raw)
    items = []
    if isinstance(overrides, dict):
        items = list(overrides.items())
    else:
        for s in overrides or []:
            if "=" not in s:
                raise SceneError(f"--set {s!r}: expected key.path=value")
            k, v = s.split("=", 1)
            try:
                items.append((k.strip(), yaml.safe_load(v)))
            except yaml.YAMLError:
                raise SceneError(f"--set {s!r}: value is not valid YAML") from None
    for key, value in items:
        parts = key.split(".")
        if not all(parts):
            raise SceneError(f"--set {key!r}: empty path component")
        node = out
        for i, part in enumerate(parts[:-1]):
            nxt = node.get(part)
            if nxt is None:
                nxt = node[part] = {}
            elif not isinstance(nxt, dict):
                raise SceneError(f"--set {key}: {'.'.join(parts[:i + 1])} is a value, not a section")
            node = nxt
        node[parts[-1]] = value
    return out


def build_scene(raw: dict) -> SceneConfig:
    cfg = _build(SceneConfig, raw, "")
    _cross_check(cfg)
    return cfg


def load_scene(path, overrides=None) -> Tuple[SceneConfig, dict]:
    """Load, override and validate a scene. Returns the config and the resolved raw mapping."""
    raw = apply_overrides(load_raw(path), overrides or [])
    return build_scene(raw), raw


def resolved_dict(cfg) -> dict:
    """The full config (defaults filled in) as plain YAML-able data."""
    def conv(o):
        if dataclasses.is_dataclass(o):
            return {f.name: conv(getattr(o, f.name)) for f in dataclasses.fields(o) if getattr(o, f.name) is not None}
        if isinstance(o, dict):
            return {k: conv(v) for k, v in o.items()}
        if isinstance(o, tuple):
            return [conv(v) for v in o]
        return o
    return conv(cfg)


# ---- cross checks ------------------------------------------------------------------------------
def body_rects(cfg: SceneConfig):
    """Rectangles (xmin, ymin, xmax, ymax) each body occupies, for overlap and domain checks.

    Returns a list of (path, kind, name, rect, is_clamp)."""
    dx = cfg.dx
    out = []
    for name, b in cfg.fluids.items():
        r = b.shape.rect
        out.append((f"fluids.{name}", "fluid", name, (*r.min, *r.max), False))
    for name, w in cfg.walls.items():
        r = w.shape.rect
        if w.shape.kind == "box":
            out.append((f"walls.{name}", "wall", name, (*r.min, *r.max), False))
        else:
            t = w.layers * dx
            (x0, y0), (x1, y1) = r.min, r.max
            out.append((f"walls.{name}", "wall", name, (x0 - t, y0 - t, x1 + t, y0), False))  # floor
            out.append((f"walls.{name}", "wall", name, (x0 - t, y0, x0, y1), False))  # left
            out.append((f"walls.{name}", "wall", name, (x1, y0, x1 + t, y1), False))  # right
            if not w.open_top:
                out.append((f"walls.{name}", "wall", name, (x0 - t, y1, x1 + t, y1 + t), False))
    for name, s in cfg.solids.items():
        r = s.shape.rect
        out.append((f"solids.{name}", "solid", name, (*r.min, *r.max), False))
        if s.clamp is not None:
            c = s.clamp.rect
            out.append((f"solids.{name}.clamp", "solid", name, (*c.min, *c.max), True))
    return out


def _cross_check(cfg: SceneConfig):
    for name, b in cfg.fluids.items():
        if b.shape.kind != "box":
            raise SceneError(f"fluids.{name}.shape: must be a box (box_outline is for walls)")
    for name, s in cfg.solids.items():
        if s.shape.kind != "box":
            raise SceneError(f"solids.{name}.shape: must be a box")
        if s.clamp is not None and s.clamp.kind != "box":
            raise SceneError(f"solids.{name}.clamp: must be a box")
    if cfg.fluids and cfg.solids and cfg.solid_dx > cfg.dx * (1 + 1e-9):
        raise SceneError(f"resolution.solid_dx: {cfg.solid_dx:g} m is coarser than dx = {cfg.dx:g} m; the solid is a "
                         f"boundary of the fluid and would leave gaps in it: give solid_dx <= dx")
    names = {}
    for section in ("fluids", "walls", "solids"):
        for n in getattr(cfg, section):
            if n in names:
                raise SceneError(f"{section}.{n}: name already used in {names[n]}; block names must be unique")
            names[n] = section
    (dx0, dy0), (dx1, dy1) = cfg.domain.min, cfg.domain.max
    tol = 1e-9
    rects = body_rects(cfg)
    for path, _, _, (x0, y0, x1, y1), _ in rects:
        if x0 < dx0 - tol or y0 < dy0 - tol or x1 > dx1 + tol or y1 > dy1 + tol:
            raise SceneError(f"{path}: occupies [{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] (wall layers included), "
                             f"outside the domain [{dx0:g}, {dx1:g}] x [{dy0:g}, {dy1:g}]")
    eps = 0.25 * cfg.dx
    for i in range(len(rects)):
        for j in range(i + 1, len(rects)):
            pa, ka, na, ra, ca = rects[i]
            pb, kb, nb, rb, cb = rects[j]
            if na == nb:
                continue
            if (ca and kb == "wall") or (cb and ka == "wall"):
                continue  # a clamp may sit inside a wall
            ox = min(ra[2], rb[2]) - max(ra[0], rb[0])
            oy = min(ra[3], rb[3]) - max(ra[1], rb[1])
            if ox > eps and oy > eps:
                raise SceneError(f"{pa} overlaps {pb} over {ox:g} m x {oy:g} m; bodies may not overlap "
                                 f"(only a solid's clamp may lie inside a wall)")
    for name, p in cfg.probes.items():
        path = f"probes.{name}"
        if p.kind == "fluid_force" and not cfg.fluids:
            raise SceneError(f"{path}: a fluid_force probe needs a fluid block")
        if p.kind in ("solid_point", "fluid_force"):
            if p.body not in cfg.solids:
                raise SceneError(f"{path}.body = {_fmt(p.body)}: names no solid block "
                                 f"(solids: {', '.join(cfg.solids) or 'none'})")
        elif p.kind == "fluid_front":
            if not cfg.fluids:
                raise SceneError(f"{path}: a fluid_front probe needs a fluid block")
            if p.body is not None and p.body not in cfg.fluids:
                raise SceneError(f"{path}.body = {_fmt(p.body)}: names no fluid block "
                                 f"(fluids: {', '.join(cfg.fluids)})")
        elif p.kind == "pressure":
            if not cfg.fluids:
                raise SceneError(f"{path}: a pressure probe needs a fluid block")
            if p.body is not None:
                raise SceneError(f"{path}.body: a pressure probe takes no body")
        elif p.kind == "fluid_max_speed":
            if not cfg.fluids:
                raise SceneError(f"{path}: a fluid_max_speed probe needs a fluid block")
            if p.body is not None or p.at is not None:
                raise SceneError(f"{path}: a fluid_max_speed probe takes no body and no at")
        elif p.kind == "water_level":
            if not cfg.fluids:
                raise SceneError(f"{path}: a water_level probe needs a fluid block")
            if p.body is not None:
                raise SceneError(f"{path}.body: a water_level probe takes no body")
    if cfg.time.dt is not None and cfg.time.dt > cfg.time.end:
        raise SceneError(f"time.dt = {cfg.time.dt}: must not exceed time.end = {cfg.time.end}")


# ---- documentation -----------------------------------------------------------------------------
def _type_name(tp) -> str:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is typing.Union:
        return _type_name([a for a in args if a is not type(None)][0])
    if origin is tuple:
        return "[x, y]"
    if origin is list:
        return f"list of {_type_name(args[0])}"
    if origin is dict:
        return f"name -> {args[1].__name__}"
    if _is_dataclass_type(tp):
        return "section"
    return tp.__name__


def scene_keys_markdown() -> str:
    lines = ["# Scene keys", "",
             "Generated from `taichi_fsi/config.py` by `python -m taichi_fsi.config > docs/scene_keys.md`.",
             "Every key a scene YAML may hold, with its meaning, unit and default. Unknown keys are errors.",
             "Sections marked *one of* take exactly one of their keys.", "",
             "| key | type | default | unit | meaning |", "|---|---|---|---|---|"]
    def walk(cls, prefix):
        hints = _hints(cls)
        for f in dataclasses.fields(cls):
            tp = hints[f.name]
            key = f"{prefix}{f.name}"
            if f.default is not dataclasses.MISSING:
                d = f.default
                default = "" if d is None else f"`{d}`"
            elif f.default_factory is not dataclasses.MISSING:
                default = f"`{f.default_factory()}`"
            else:
                default = "**required**"
            doc = f.metadata.get("doc", "")
            if f.metadata.get("choices"):
                doc += " (one of: " + ", ".join(f.metadata["choices"]) + ")"
            inner = tp
            if typing.get_origin(tp) is typing.Union:
                inner = [a for a in typing.get_args(tp) if a is not type(None)][0]
            if getattr(inner, "_one_of", False):
                doc += " — *one of*"
            doc = doc.replace("|", "\\|")  # a |r| in the text would end the table cell
            lines.append(f"| `{key}` | {_type_name(tp)} | {default} | {f.metadata.get('unit', '')} | {doc} |")
            if typing.get_origin(inner) is dict:
                sub = typing.get_args(inner)[1]
                walk(sub, f"{key}.<name>.")
            elif _is_dataclass_type(inner):
                walk(inner, f"{key}.")
    walk(SceneConfig, "")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover
    sys.stdout.write(scene_keys_markdown())
