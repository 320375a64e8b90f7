"""Scene sections of the solvers: the fluid's pressure solve and free surface, particle shifting,
the solid's time stepping and gradient, and the fluid-structure coupling."""
from __future__ import annotations

from dataclasses import dataclass

from .fields import at_least_one, cfl_range, nonnegative, opt, positive


@dataclass(frozen=True)
class PCGConfig:
    tol: float = opt(1.0e-6, "relative residual tolerance |r| / |b|", "", positive)
    max_iter: int = opt(1000, "iteration cap; reaching it without converging is reported (summary pcg.not_converged)", "", at_least_one)
    preconditioner: str = opt("two_level", "preconditioner: two_level (Jacobi plus an exact coarse solve on the "
                              "neighbour grid's cells, taichi_fsi/coarse.py: several times fewer iterations) or jacobi "
                              "(METHOD.md 2's baseline)", choices=("jacobi", "two_level"))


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


@dataclass(frozen=True)
class TurbulenceConfig:
    model: str = opt("none", "sub-particle-scale turbulence model, eq. [3]", choices=("none", "smagorinsky"))
    z: float = opt(0.15, "Smagorinsky constant (0.1 .. 0.25), length scale D = h", "", positive)


@dataclass(frozen=True)
class FluidSolverConfig:
    pcg: PCGConfig = opt(None, "pressure Poisson solve")
    free_surface: FreeSurfaceConfig = opt(None, "free-surface detection and blend")
    turbulence: TurbulenceConfig = opt(None, "turbulence model")
    pressure_gradient: str = opt("symmetric", "pressure gradient in the correction: symmetric (eqs. [8, 10], "
                                 "momentum-conserving, repulsive) or corrected_difference (eqs. [7, 13], exact for "
                                 "linear P, also in truncated support)", choices=("symmetric", "corrected_difference"))
    wall_pressure: str = opt("solve", "wall pressure in the fluid's gradient: solve (the PPE's own wall unknowns) or "
                             "adami_strict (re-extrapolated from the fluid with the hydrostatic term alone, Adami et al. "
                             "2012, clamped at 0: hydrostatic walls exactly, also next to the water line, where the "
                             "solved value of a wall column away from the water is ~0.6 rho g dx too high and drives a "
                             "circulation; with pressure_gradient: corrected_difference it holds the still tank, "
                             "docs/fluid.md)", choices=("solve", "adami_strict"))
    density_invariance: float = opt(0.0, "relaxed density-invariance term gamma (Asai et al. 2012) added to the PPE source of "
                                    "interior particles: gamma rho (sigma - sigma0) / (sigma0 dt^2), sigma = sum V W; 0 = off "
                                    "(METHOD.md's pure velocity-divergence PPE)", "", nonnegative)
    contact_distance: float = opt(0.75, "no-penetration guard: a fluid particle closer than this (in dx) to a boundary "
                                  "particle loses the velocity component towards it (0: off)", "dx", nonnegative)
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
    gradient_order: int = opt(2, "completeness of the corrected reference gradient: 1 = L0 grad0 W (exact for linear "
                              "fields, METHOD.md 4); 2 = also exact for quadratic fields (moving least squares with "
                              "the same weights; equal to 1 in a full support, fixes the bending strain at free "
                              "surfaces)", "",
                              lambda v: None if v in (1, 2) else "must be 1 or 2")


@dataclass(frozen=True)
class CouplingConfig:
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

