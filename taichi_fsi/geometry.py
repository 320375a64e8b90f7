"""Initial particle layouts from the scene's shapes (numpy, set-up only).

A ``box`` is filled at the lattice points ``min + (i + 1/2) dx`` that lie inside it; a ``circle`` or
``polygon`` on the same rule, the lattice ``bounds.min + (i + 1/2) dx`` of its enclosing rectangle,
keeping the points whose centre is inside the shape (distance to the centre, the even-odd rule). A
polygon that is a rectangle is filled as that box. A wall
``box_outline`` names a tank's inner faces; its ``layers`` rows of wall particles sit outside them
(the floor and top rows span the corners). A solid's ``clamp`` box adds particles held at U = 0;
wall particles inside a clamp (by dx/4 or more) give way to the clamp's.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List

import numpy as np

from .config import Box, SceneConfig, Shape

__all__ = ["Layout", "continued_lattice", "fill_box", "fill_shape", "fluid_layout", "inside_polygon", "inside_shape",
           "outline_layers", "solid_layout", "wall_layout"]


def continued_lattice(origin, b: Box, dx: float) -> np.ndarray:
    """The lattice origin + (i + 1/2) dx (i any integer) continued into box b: the points with
    b.min <= p < b.max on each axis. A clamp is filled this way, on its body's lattice, so that the
    clamp's first row sits exactly one spacing from the body's last one whatever the clamp box's
    depth (filled on its own lattice, a 9.6 mm clamp under the 3 mm baffle leaves a 1.2 dx gap, 1.75 dx
    at 0.75 mm, and the obstacle bends 46-58 % more than a clamped beam)."""
    axes = []
    for k in range(2):
        lo = int(np.floor((b.min[k] - origin[k]) / dx - 0.5)) - 1
        hi = int(np.ceil((b.max[k] - origin[k]) / dx - 0.5)) + 1
        p = origin[k] + (np.arange(lo, hi + 1) + 0.5) * dx
        tol = 1e-9 * dx
        axes.append(p[(p >= b.min[k] - tol) & (p < b.max[k] - tol)])
    x, y = np.meshgrid(axes[0], axes[1], indexing="ij")
    return np.stack([x.ravel(), y.ravel()], axis=1)


def fill_box(b: Box, dx: float) -> np.ndarray:
    """The lattice b.min + (i + 1/2) dx inside b (its own lattice)."""
    return continued_lattice(b.min, b, dx)


def inside_polygon(x: np.ndarray, points) -> np.ndarray:
    """Which points of x (n, 2) lie inside the polygon (even-odd rule: a ray towards +x crosses its
    edges an odd number of times; a point on an edge may fall either side)."""
    px, py = x[:, 0], x[:, 1]
    inside = np.zeros(len(x), bool)
    pts = [tuple(map(float, p)) for p in points]
    for (x1, y1), (x2, y2) in zip(pts, pts[-1:] + pts[:-1]):
        straddles = (y1 > py) != (y2 > py)  # a horizontal edge never straddles
        t = np.where(straddles, (py - y1) / np.where(y2 != y1, y2 - y1, 1.0), 0.0)
        inside ^= straddles & (px < x1 + t * (x2 - x1))
    return inside


def inside_shape(shape: Shape, x: np.ndarray) -> np.ndarray:
    """Which points of x (n, 2) lie inside a box, circle or polygon (strictly, for a box)."""
    x = np.asarray(x, float).reshape(-1, 2)
    if shape.kind in ("box", "box_outline"):
        return _inside(x, shape.bounds(), 0.0)
    if shape.kind == "circle":
        c, r = shape.circle.center, shape.circle.radius
        return (x[:, 0] - c[0]) ** 2 + (x[:, 1] - c[1]) ** 2 < r * r
    return inside_polygon(x, shape.polygon.points)


def fill_shape(shape: Shape, dx: float) -> np.ndarray:
    """The lattice points of a box, circle or polygon: bounds.min + (i + 1/2) dx inside its bounds whose
    centre is inside the shape."""
    if shape.kind == "box":
        return fill_box(shape.box, dx)
    b = shape.bounds()
    x = continued_lattice(b.min, b, dx)
    return x[inside_shape(shape, x)]


def _rect_points(x0, y0, x1, y1, dx):
    return fill_box(Box(min=(x0, y0), max=(x1, y1)), dx)


def outline_layers(b: Box, dx: float, layers: int, open_top: bool) -> np.ndarray:
    (x0, y0), (x1, y1) = b.min, b.max
    t = layers * dx
    parts = [_rect_points(x0 - t, y0 - t, x1 + t, y0, dx),  # floor with corners
             _rect_points(x0 - t, y0, x0, y1, dx),  # left
             _rect_points(x1, y0, x1 + t, y1, dx)]  # right
    if not open_top:
        parts.append(_rect_points(x0 - t, y1, x1 + t, y1 + t, dx))
    return np.concatenate(parts, axis=0)


def _inside(x: np.ndarray, b: Box, margin: float) -> np.ndarray:
    return ((x[:, 0] > b.min[0] - margin) & (x[:, 0] < b.max[0] + margin)
            & (x[:, 1] > b.min[1] - margin) & (x[:, 1] < b.max[1] + margin))


@dataclass
class Layout:
    """Particles of one phase: positions and the index of the block each belongs to."""
    x: np.ndarray  # (n, 2)
    block: np.ndarray  # (n,) int32, index into names
    names: List[str]
    extra: Dict[str, np.ndarray]

    @property
    def n(self) -> int:
        return len(self.x)

    def count(self, name: str) -> int:
        return int(np.sum(self.block == self.names.index(name)))


def _layout(pieces, names, extra_keys=()):
    xs = [p[0] for p in pieces]
    if not xs:
        return Layout(np.zeros((0, 2)), np.zeros(0, np.int32), names, {k: np.zeros(0) for k in extra_keys})
    x = np.concatenate(xs, axis=0)
    block = np.concatenate([np.full(len(p[0]), p[1], np.int32) for p in pieces])
    extra = {k: np.concatenate([p[2][k] for p in pieces]) for k in extra_keys}
    return Layout(x, block, names, extra)


def fluid_layout(cfg: SceneConfig) -> Layout:
    dx = cfg.dx
    names = list(cfg.fluids)
    pieces = []
    for i, b in enumerate(cfg.fluids.values()):
        x = fill_shape(b.shape, dx)
        if b.jitter > 0:
            rng = np.random.default_rng(b.jitter_seed)
            x = x + rng.uniform(-b.jitter, b.jitter, x.shape) * dx
        pieces.append((x, i, {}))
    return _layout(pieces, names)


def solid_layout(cfg: SceneConfig) -> Layout:
    """Solid particles (at resolution.solid_dx): each body's shape plus its clamp box, on the body's
    lattice; extra['clamped'] flags clamp particles."""
    dx = cfg.solid_dx
    names = list(cfg.solids)
    pieces = []
    for i, s in enumerate(cfg.solids.values()):
        body = fill_shape(s.shape, dx)
        clamp_pts = continued_lattice(s.shape.bounds().min, s.clamp.box, dx) if s.clamp is not None else np.zeros((0, 2))
        if len(clamp_pts):  # a clamp overlapping the body itself: the body's particles there are clamped
            inb = _inside(body, s.clamp.box, -1e-9 * dx)
            # on the same lattice, a clamp point strictly inside the body's shape is a body particle
            if s.shape.kind == "box":
                clamp_pts = clamp_pts[~_inside(clamp_pts, s.shape.box, -1e-9 * dx)]
            else:
                clamp_pts = clamp_pts[~inside_shape(s.shape, clamp_pts)]
            clamped = np.concatenate([inb, np.ones(len(clamp_pts), bool)])
        else:
            clamped = np.zeros(len(body), bool)
        x = np.concatenate([body, clamp_pts], axis=0)
        pieces.append((x, i, {"clamped": clamped.astype(np.int32)}))
    return _layout(pieces, names, ("clamped",))


def wall_layout(cfg: SceneConfig) -> Layout:
    """Wall particles; extra['velocity'] is each particle's prescribed velocity."""
    dx = cfg.dx
    names = list(cfg.walls)
    clamps = [s.clamp.box for s in cfg.solids.values() if s.clamp is not None]
    pieces = []
    for i, w in enumerate(cfg.walls.values()):
        if w.shape.kind == "box_outline":
            x = outline_layers(w.shape.box_outline, dx, w.layers, w.open_top)
        else:  # a filled wall: box, circle, polygon
            x = fill_shape(w.shape, dx)
        for c in clamps:
            # only the wall particles a quarter spacing or more inside the clamp box give way: with a
            # margin outside it, a clamp off the wall's lattice (the baffle's faces at x = 0.286 and
            # 0.298 on a 4 mm lattice from -0.012) clears a 1.5 dx gap on either side of it in the
            # floor, wide enough for a fluid particle to leave through at the obstacle's foot
            x = x[~_inside(x, c, -0.25 * dx)]
        vel = np.tile(np.asarray(w.velocity, float), (len(x), 1))
        pieces.append((x, i, {"velocity": vel}))
    return _layout(pieces, names, ("velocity",))
