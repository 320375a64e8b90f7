"""Scene sections of the domain, the resolution, the time stepping and the bodies (fluid blocks,
walls, elastic solids with their material and initial velocity)."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import List, Optional

from .fields import (SceneError, Vec2, at_least_one, cfl_range, jitter_range, nonnegative, opt, poisson_range,
                     positive, req)


def given_key(section, required: bool = False) -> Optional[str]:
    """The key set in a *one of* section (the first not None), or None (``required``: a ValueError; the
    loader gives every such section exactly one)."""
    k = next((f.name for f in dataclasses.fields(section) if getattr(section, f.name) is not None), None)
    if k is None and required:
        raise ValueError(f"a {type(section).__name__} section with none of its keys")
    return k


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
class Circle:
    """A disc given by its centre and radius."""
    center: Vec2 = req("centre", "m")
    radius: float = req("radius; more than the body's lattice spacing (resolution.dx, a solid's solid_dx)", "m",
                        positive)


def _orient(a, b, c) -> float:
    """Twice the signed area of the triangle a, b, c (> 0: counter-clockwise)."""
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def _on_segment(a, b, p, tol) -> bool:
    """p (collinear with a, b) lies on the segment a-b."""
    return (min(a[0], b[0]) - tol <= p[0] <= max(a[0], b[0]) + tol
            and min(a[1], b[1]) - tol <= p[1] <= max(a[1], b[1]) + tol)


def segments_meet(a, b, c, d, tol: float = 0.0) -> bool:
    """The closed segments a-b and c-d have a point in common (a crossing, a touch or a collinear overlap)."""
    d1, d2, d3, d4 = _orient(c, d, a), _orient(c, d, b), _orient(a, b, c), _orient(a, b, d)
    if ((d1 > tol and d2 < -tol) or (d1 < -tol and d2 > tol)) and ((d3 > tol and d4 < -tol) or (d3 < -tol and d4 > tol)):
        return True
    return ((abs(d1) <= tol and _on_segment(c, d, a, tol)) or (abs(d2) <= tol and _on_segment(c, d, b, tol))
            or (abs(d3) <= tol and _on_segment(a, b, c, tol)) or (abs(d4) <= tol and _on_segment(a, b, d, tol)))


def polygon_area(points) -> float:
    """Signed area of the polygon (shoelace; > 0 for counter-clockwise points)."""
    n = len(points)
    return 0.5 * sum(points[i][0] * points[(i + 1) % n][1] - points[(i + 1) % n][0] * points[i][1] for i in range(n))


@dataclass(frozen=True)
class Polygon:
    """A simple polygon: its corners in order, either orientation, the last joined to the first."""
    points: List[Vec2] = req("corners [[x, y], ...] in order (clockwise or counter-clockwise; the last joins the "
                             "first): 3 or more, a non-zero area, no two edges crossing or touching", "m")

    def validate(self, path):
        pts, n = self.points, len(self.points)
        where = f"{path}.points"
        if n < 3:
            raise SceneError(f"{where}: {n} points; a polygon needs 3 or more")
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        size = max(max(xs) - min(xs), max(ys) - min(ys))
        for i in range(n):
            a, b = pts[i], pts[(i + 1) % n]
            if math.hypot(b[0] - a[0], b[1] - a[1]) <= 1e-12 * size:
                raise SceneError(f"{where}[{i}] = {list(a)}: the same point as its successor; a polygon's "
                                 f"consecutive corners must differ")
        tol = 1e-12 * size * size
        for i in range(n):
            a, b = pts[i], pts[(i + 1) % n]
            for j in range(i + 1, n):
                c, d = pts[j], pts[(j + 1) % n]
                if j == i + 1 or (i == 0 and j == n - 1):  # adjacent edges: they may share their one corner only
                    far = d if j == i + 1 else c  # the other edge's corner that is not the shared one
                    near = a if j == i + 1 else b  # this edge's corner that is not the shared one
                    if (abs(_orient(a, b, far)) <= tol and _on_segment(a, b, far, tol)) or (
                            abs(_orient(c, d, near)) <= tol and _on_segment(c, d, near, tol)):
                        raise SceneError(f"{where}: edges {i} and {j} fold back onto each other; a polygon must "
                                         f"be simple (no self-crossing)")
                    continue
                if segments_meet(a, b, c, d, tol):
                    raise SceneError(f"{where}: edge {i} ({list(a)} -> {list(b)}) crosses edge {j} "
                                     f"({list(c)} -> {list(d)}); a polygon must be simple (no self-crossing)")
        if abs(polygon_area(pts)) <= 1e-12 * size * size:
            raise SceneError(f"{where}: the polygon has zero area; its points must enclose a region")


@dataclass(frozen=True)
class Shape:
    """Exactly one of the shape kinds."""
    _one_of = True
    box: Optional[Box] = opt(None, "filled rectangle: particles at lattice points min + (i + 1/2) dx")
    box_outline: Optional[Box] = opt(
        None, "a tank: the rectangle gives the inner faces; wall layers are placed outside them (walls only)")
    circle: Optional[Circle] = opt(
        None, "filled disc: the lattice points bounds.min + (i + 1/2) dx (bounds the enclosing square) whose centre "
        "is inside the circle")
    polygon: Optional[Polygon] = opt(
        None, "filled simple polygon: the lattice points bounds.min + (i + 1/2) dx (bounds the enclosing rectangle) "
        "inside it; a wall polygon is a thick wall of those particles (a sloping beach: give it 3 or more "
        "particle rows under the slope)")

    @property
    def kind(self) -> str:
        return given_key(self, required=True)

    def bounds(self) -> Box:
        """The enclosing axis-aligned rectangle (a box_outline's inner faces; its layers lie outside)."""
        if self.box is not None:
            return self.box
        if self.box_outline is not None:
            return self.box_outline
        if self.circle is not None:
            (cx, cy), r = self.circle.center, self.circle.radius
            return Box(min=(cx - r, cy - r), max=(cx + r, cy + r))
        xs, ys = [p[0] for p in self.polygon.points], [p[1] for p in self.polygon.points]
        return Box(min=(min(xs), min(ys)), max=(max(xs), max(ys)))

    def area(self) -> float:
        """The region's exact area (box, circle, polygon; a box_outline has none of its own)."""
        if self.circle is not None:
            return math.pi * self.circle.radius ** 2
        if self.polygon is not None:
            return abs(polygon_area(self.polygon.points))
        if self.box is not None:
            b = self.box
            return (b.max[0] - b.min[0]) * (b.max[1] - b.min[1])
        raise ValueError("a box_outline has no area of its own")


CLAMP_PIECE_KINDS = ("box", "circle", "polygon")


@dataclass(frozen=True)
class Clamp:
    """Where a solid body is held: one shape (box, circle or polygon) or several pieces (a plate held at
    both ends). Filled on the body's own lattice; a piece may lie inside a wall (its particles there give
    way) or overlap the body (the body's particles inside it are held). A bare list is its pieces
    (``clamp: [{box: ...}, {box: ...}]``)."""
    _one_of = True
    _list_key = "pieces"
    box: Optional[Box] = opt(None, "a rectangle of clamp particles")
    circle: Optional[Circle] = opt(None, "a disc of clamp particles (the lattice points whose centre is inside it)")
    polygon: Optional[Polygon] = opt(None, "a simple polygon of clamp particles (the lattice points inside it)")
    pieces: Optional[List[Shape]] = opt(None, "several clamp shapes, each a box, circle or polygon as in "
                                        "solids.<name>.shape (e.g. [{box: ...}, {box: ...}] for a plate held at "
                                        "both ends); a lattice point inside two pieces is one particle")

    @property
    def kind(self) -> str:
        return given_key(self, required=True)

    def shapes(self) -> List[Shape]:
        """The clamp's pieces as shapes (one for a box, circle or polygon)."""
        if self.pieces is not None:
            return list(self.pieces)
        return [Shape(**{self.kind: getattr(self, self.kind)})]

    def bounds(self) -> Box:
        """The rectangle enclosing every piece."""
        bs = [s.bounds() for s in self.shapes()]
        return Box(min=(min(b.min[0] for b in bs), min(b.min[1] for b in bs)),
                   max=(max(b.max[0] for b in bs), max(b.max[1] for b in bs)))

    def validate(self, path):
        if self.pieces is None:
            return
        if not self.pieces:
            raise SceneError(f"{path}.pieces = []: give one or more shapes (or no clamp: a free body)")
        for i, s in enumerate(self.pieces):
            if s.kind not in CLAMP_PIECE_KINDS:
                raise SceneError(f"{path}.pieces[{i}].{s.kind}: a clamp piece is a box, circle or polygon "
                                 f"(box_outline is for walls)")


@dataclass(frozen=True)
class Domain:
    min: Vec2 = req("lower-left corner of the simulation domain; a fluid particle leaving it is handled by "
                    "outflow, a wall or solid particle leaving it stops the run", "m")
    max: Vec2 = req("upper-right corner of the simulation domain", "m")
    outflow: str = opt("remove", "a fluid particle leaving the domain (spray over an open tank's wall): remove takes it "
                       "out of the run and counts it (summary.json particles_removed, first_removal), stop ends the "
                       "run as unstable, naming it", choices=("remove", "stop"))

    def validate(self, path):
        Box.validate(self, path)


@dataclass(frozen=True)
class Resolution:
    dx: float = req("initial particle spacing", "m", positive)
    h_factor: float = opt(1.2, "smoothing length h = h_factor * dx (METHOD.md section 1: 1.2)", "", positive)
    h: Optional[float] = opt(None, "smoothing length; overrides h_factor when set", "m", positive)
    solid_dx: Optional[float] = opt(None, "particle spacing of the solid bodies (default: dx; not coarser than dx when "
                                    "there is fluid): the solid's smoothing length scales with it, and in the fluid's "
                                    "pressure solve each solid particle counts with its own volume solid_dx^2. A thin body "
                                    "needs 4 or more particles through its thickness to bend like a plate", "m", positive)
    playground_dx: Optional[float] = opt(None, "fluid spacing of `taichi-fsi playground` (a coarse one, so that the window "
                                         "moves at several frames a second on 2 cores; its dx slider rebuilds at another); "
                                         "unset: dx", "m", positive)
    playground_solid_dx: Optional[float] = opt(None, "solid spacing of the playground; unset: solid_dx (or dx) scaled by "
                                               "playground_dx / dx", "m", positive)


@dataclass(frozen=True)
class TimeConfig:
    end: float = req("simulated end time", "s", positive)
    cfl: float = opt(0.25, "fluid Courant number Cr in dt_F = Cr h / U_max", "", cfl_range)
    viscous_cfl: float = opt(0.125, "viscous limit dt <= viscous_cfl h^2 / nu", "", cfl_range)
    force_cfl: float = opt(0.25, "acceleration limit dt <= force_cfl sqrt(h / a_max), a_max the largest fluid "
                           "velocity change per unit time of the last step (Monaghan's force condition; 0: off)",
                           "", nonnegative)
    dt: Optional[float] = opt(None, "fixed fluid time step (tests and studies); unset: from the CFL and viscous limits", "s", positive)
    dt_max: Optional[float] = opt(None, "upper bound on the adaptive fluid step (unset: none)", "s", positive)
    free_fall_floor: bool = opt(True, "the cfl limit reads at least the free-fall speed sqrt(2 g H) of the tallest "
                                "fluid block; false: the flow's own speed, and the force limit at least |g| (a measurement "
                                "key, docs/METHOD.md 7.8)")


@dataclass(frozen=True)
class FluidBlock:
    shape: Shape = req("region filled with fluid particles (box, circle or polygon), except where walls and solids "
                       "are: it may overlap them (a body under water, a block clear of the floor), and its lattice "
                       "points closer to a wall or solid particle than 0.75 of their mean spacing (dx + the "
                       "particle's spacing) / 2 are left out (0.75 dx from a wall; the quarter spacing two boxes may "
                       "overlap by), so the water fills the shape less the bodies, with a gap of 0 to 1 spacing "
                       "along their outlines. Two fluid shapes may not overlap")
    density: float = opt(1000.0, "reference density rho; every fluid block takes the same (the pressure solve has one "
                         "rho: a second density is a scene error)", "kg/m^3", positive)
    dynamic_viscosity: float = opt(1.0e-3, "dynamic viscosity mu (nu = mu / rho)", "Pa s", nonnegative)
    initial_pressure: str = opt("hydrostatic", "initial pressure: hydrostatic (rho g depth below the block top, its "
                                "shape's highest point) or zero",
                                choices=("hydrostatic", "zero"))
    jitter: float = opt(0.0, "a disordered start: each particle moved by a uniform random amount in [-jitter, jitter] dx "
                        "on each axis, seeded by jitter_seed (each particle stays inside its own lattice cell; 0 keeps "
                        "the lattice)", "dx", jitter_range)
    jitter_seed: int = opt(0, "seed of the jitter's random generator (the same seed, the same start)")


@dataclass(frozen=True)
class MotionTable:
    """A velocity program: v(t) linear between the knots, the first value before t[0], the last after
    t[-1]; the displacement is its exact integral from t = 0."""
    t: List[float] = req("knot times, strictly increasing, 2 or more, the first >= 0", "s")
    velocity: List[Vec2] = req("velocity [vx, vy] at each knot (as many as t)", "m/s")

    def validate(self, path):
        t, v = self.t, self.velocity
        if len(t) < 2:
            raise SceneError(f"{path}.t = {list(t)}: {len(t)} entries; a table needs 2 or more (a constant "
                             f"velocity is motion.velocity)")
        if len(v) != len(t):
            raise SceneError(f"{path}.velocity: {len(v)} entries against {len(t)} in {path}.t; give one "
                             f"velocity per time")
        if t[0] < 0:
            raise SceneError(f"{path}.t[0] = {t[0]}: must be >= 0 (the run starts at t = 0)")
        for k in range(1, len(t)):
            if not t[k] > t[k - 1]:
                raise SceneError(f"{path}.t[{k}] = {t[k]}: must be > t[{k - 1}] = {t[k - 1]} (the times must "
                                 f"be strictly increasing)")


@dataclass(frozen=True)
class MotionSinusoid:
    """Displacement amplitude sin(2 pi t / period) (a piston wave maker)."""
    amplitude: Vec2 = req("displacement amplitude [ax, ay]", "m")
    period: float = req("period T", "s", positive)


@dataclass(frozen=True)
class MotionRotation:
    """Angle amplitude sin(2 pi t / period) about the centre, counter-clockwise positive (a flap wave
    maker hinged at the centre)."""
    center: Vec2 = req("centre of rotation (a flap's hinge)", "m")
    amplitude: float = req("angle amplitude theta", "rad")
    period: float = req("period T", "s", positive)


@dataclass(frozen=True)
class Motion:
    """A wall's prescribed rigid motion from t = 0: its particles sit at the law's position and carry
    its velocity at every step (exactly one form)."""
    _one_of = True
    velocity: Optional[Vec2] = opt(None, "constant translation velocity [vx, vy] from t = 0", "m/s")
    table: Optional[MotionTable] = opt(None, "translation velocity from a table: linear in time between the "
                                       "knots, held at the last value after them")
    sinusoid: Optional[MotionSinusoid] = opt(None, "translation, displacement amplitude sin(2 pi t / period)")
    rotation: Optional[MotionRotation] = opt(None, "rotation about a centre, angle amplitude sin(2 pi t / period)")

    @property
    def kind(self) -> str:
        return given_key(self, required=True)


@dataclass(frozen=True)
class WallBlock:
    shape: Shape = req("box_outline (a tank, layers outside the inner faces), or a box, circle or polygon filled "
                       "with wall particles (a rigid block, a cylinder, a sloping floor)")
    open_top: bool = opt(False, "box_outline only: leave the top face open")
    layers: int = opt(3, "box_outline: number of wall particle layers (3 fill the 2h = 2.4 dx support)", "", at_least_one)
    velocity: Vec2 = opt([0.0, 0.0], "prescribed wall velocity seen by the pressure solve and viscosity (the wall does "
                         "not move; a wall that moves: motion)", "m/s")
    motion: Optional[Motion] = opt(None, "prescribed rigid motion (a piston, a flap, a lifted gate); the wall's particles "
                                   "move with it and the solve, viscosity and shifting see its velocity; a particle "
                                   "carried out of the domain leaves the run (default: the wall stands still)")

    def validate(self, path):
        if self.motion is not None and tuple(self.velocity) != (0.0, 0.0):
            raise SceneError(f"{path}.velocity = {list(self.velocity)}: a wall with a motion takes its velocity from "
                             f"{path}.motion; give one of velocity, motion")


@dataclass(frozen=True)
class Material:
    """Linear elastic, plane strain. Give density, poisson and one of youngs_modulus / bulk_modulus."""
    density: float = req("reference density rho0", "kg/m^3", positive)
    poisson: float = req("Poisson ratio nu", "", poisson_range)
    youngs_modulus: Optional[float] = opt(None, "Young's modulus E", "Pa", positive)
    bulk_modulus: Optional[float] = opt(None, "bulk modulus K; E = 3 K (1 - 2 nu)", "Pa", positive)
    model: str = opt("hooke_almansi", "hooke_almansi: Cauchy stress by Hooke's law on the Euler-Almansi strain "
                     "(METHOD.md 4, eqs. [35-39]); saint_venant_kirchhoff: second Piola-Kirchhoff stress by Hooke's "
                     "law on the Green-Lagrange strain (hyperelastic, the same law to first order in the strain)",
                     choices=("hooke_almansi", "saint_venant_kirchhoff"))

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
        return given_key(self) or "none"


@dataclass(frozen=True)
class SolidBlock:
    shape: Shape = req("region of the elastic body (box, circle or polygon); its particles share the shape's mass, "
                       "density x shape area, equally, also where the box is no multiple of solid_dx or the "
                       "lattice's area is not the circle's or polygon's (their density is scaled to it, the moduli "
                       "stay the material's)")
    material: Material = req("elastic material")
    clamp: Optional[Clamp] = opt(None, "particles held at U = 0 on the body's lattice: a box, circle or polygon, or "
                                 "pieces (several of them; a bare list [shape, shape] is the same); may lie inside a wall, whose particles there give way "
                                 "(those a quarter spacing or more inside it)")
    initial_velocity: Optional[InitialVelocity] = opt(None, "initial velocity field (default: at rest)")
    damping: float = opt(0.0, "Rayleigh mass-proportional damping xi, eq. [45]", "1/s", nonnegative)
    friction: float = opt(0.0, "Coulomb friction coefficient of the body against the walls it touches "
                          "(solid_solver.contact): a surface particle pressed into a wall and sliding along it feels a "
                          "tangential force against its slide of up to friction x its contact force, never more than "
                          "stops the slide in one solid step (it only takes energy out); 0: frictionless",
                          "", nonnegative)
    clamp_condition: str = opt("fixed", "fixed: clamp particles keep U = 0 and carry stress (METHOD.md 4); mirror: they "
                               "are stress-free ghosts of the body particles mirrored across the clamp face, U_ghost = "
                               "-U_mirror, so U = 0 on the face itself. Each clamp piece must lie against one face of the shape's "
                               "bounding box, outside it, and be no wider than the body along that face (each of its "
                               "particles within the kernel support of the face needs a body particle at its image); "
                               "a scene error names the piece otherwise. fixed takes any clamp",
                               choices=("fixed", "mirror"))

    def particle_density(self, solid_dx: float) -> float:
        """Density rho0 each particle of this body carries; the solid solver, its time step and the
        coupling's load all use it. The particles carry the mass of the box, density x box area, shared
        equally: each particle's density is the material's scaled by box area / (particles x solid_dx^2).
        A box that is no multiple of solid_dx keeps its mass: the 79 x 5 mm gate on a 2 mm lattice is
        2 x 39 particles, 3.12e-4 m^2 of lattice against 3.95e-4 m^2 of gate, so each particle weighs
        1.266 times density x solid_dx^2. A circle or polygon shares density x its exact area the same
        way over the particles filled in it. The moduli are the material's, so the body's stiffness is its
        lattice's; its wave speeds follow the particle density."""
        b = self.shape.box
        if b is None:  # a circle or polygon: its exact area over the lattice's
            from ..geometry import fill_shape  # geometry reads this package: imported where it is used
            n = len(fill_shape(self.shape, solid_dx))
            return self.material.density * self.shape.area() / (n * solid_dx * solid_dx)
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

