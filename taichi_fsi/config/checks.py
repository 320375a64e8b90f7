"""Cross-checks of a converted scene: rules that span keys (shape kinds, unique names, bodies inside the
domain and not overlapping, probes naming existing bodies, the time step)."""
from __future__ import annotations

from .fields import SceneError, _fmt
from .schema import SceneConfig

_TOL = 1e-9  # relative / absolute slack of the geometric comparisons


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


def _check_shapes(cfg: SceneConfig):
    """Fluid and solid bodies (and clamps) are boxes; the solid is no coarser than the fluid."""
    for name, b in cfg.fluids.items():
        if b.shape.kind != "box":
            raise SceneError(f"fluids.{name}.shape: must be a box (box_outline is for walls)")
    for name, s in cfg.solids.items():
        if s.shape.kind != "box":
            raise SceneError(f"solids.{name}.shape: must be a box")
        if s.clamp is not None and s.clamp.kind != "box":
            raise SceneError(f"solids.{name}.clamp: must be a box")
    if cfg.fluids and cfg.solids and cfg.solid_dx > cfg.dx * (1 + _TOL):
        raise SceneError(f"resolution.solid_dx: {cfg.solid_dx:g} m is coarser than dx = {cfg.dx:g} m; the solid is a "
                         f"boundary of the fluid and would leave gaps in it: give solid_dx <= dx")


def _check_unique_names(cfg: SceneConfig):
    names = {}
    for section in ("fluids", "walls", "solids"):
        for n in getattr(cfg, section):
            if n in names:
                raise SceneError(f"{section}.{n}: name already used in {names[n]}; block names must be unique")
            names[n] = section


def _check_inside_domain(cfg: SceneConfig, rects):
    (dx0, dy0), (dx1, dy1) = cfg.domain.min, cfg.domain.max
    for path, _, _, (x0, y0, x1, y1), _ in rects:
        if x0 < dx0 - _TOL or y0 < dy0 - _TOL or x1 > dx1 + _TOL or y1 > dy1 + _TOL:
            raise SceneError(f"{path}: occupies [{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] (wall layers included), "
                             f"outside the domain [{dx0:g}, {dx1:g}] x [{dy0:g}, {dy1:g}]")


def _check_no_overlap(cfg: SceneConfig, rects):
    """No two bodies overlap by more than dx / 4 on both axes; a solid's clamp may lie inside a wall."""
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


def _check_probe(cfg: SceneConfig, name: str, p):
    """A probe's kind has what it reads: a fluid, the solid or fluid block it names, no body it ignores."""
    path = f"probes.{name}"
    if p.kind == "fluid_force" and not cfg.fluids:
        raise SceneError(f"{path}: a fluid_force probe needs a fluid block")
    if p.kind in ("solid_point", "fluid_force"):
        if p.body not in cfg.solids:
            raise SceneError(f"{path}.body = {_fmt(p.body)}: names no solid block "
                             f"(solids: {', '.join(cfg.solids) or 'none'})")
        return
    if not cfg.fluids:
        raise SceneError(f"{path}: a {p.kind} probe needs a fluid block")
    if p.kind == "fluid_front":
        if p.body is not None and p.body not in cfg.fluids:
            raise SceneError(f"{path}.body = {_fmt(p.body)}: names no fluid block "
                             f"(fluids: {', '.join(cfg.fluids)})")
    elif p.kind == "fluid_max_speed":
        if p.body is not None or p.at is not None:
            raise SceneError(f"{path}: a fluid_max_speed probe takes no body and no at")
    elif p.body is not None:  # pressure, water_level
        raise SceneError(f"{path}.body: a {p.kind} probe takes no body")


def cross_check(cfg: SceneConfig):
    """The rules that span keys; raises SceneError naming the key path, the value and the rule."""
    _check_shapes(cfg)
    _check_unique_names(cfg)
    rects = body_rects(cfg)
    _check_inside_domain(cfg, rects)
    _check_no_overlap(cfg, rects)
    for name, p in cfg.probes.items():
        _check_probe(cfg, name, p)
    if cfg.time.dt is not None and cfg.time.dt > cfg.time.end:
        raise SceneError(f"time.dt = {cfg.time.dt}: must not exceed time.end = {cfg.time.end}")
