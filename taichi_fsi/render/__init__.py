"""Off-screen rendering (no window, no GPU): frames, video, snapshots and figure mirrors.

Two paths, both reading numpy particle snapshots (the dict of ``Simulation.particles()``) only:

- the *frame path* (``frames/NNNNN.png``, ``video.mp4``, ``snapshots/t_<time>.png``): a Taichi
  kernel splats every particle as a disc of radius dx/2 into one image field (colour from a
  colormap lookup table held in a field; walls grey; background white). The raster is pasted into
  a matplotlib "chrome" template (axes in metres, colour bar with units) that is drawn once per
  colour range, and a time stamp is drawn with PIL. Per frame there is no matplotlib call and no
  Python loop over particles: milliseconds per frame.
- the *figure path*: ``draw_particles(ax, parts, field, dx, ...)`` draws a snapshot on a matplotlib
  axis (every paper-figure mirror uses it) and ``snapshot_sheet(...)`` lays several snapshots out as
  panels of one figure (paper Fig. 7).

``RunRenderer`` is driven by the stepper: ``frame(sim, index)``, ``maybe_snapshot(sim)``,
``close(sim, summary)``; its own time (frames, snapshots, video) goes into ``sim.timers["render"]``.

Modules (each imports only those above it):

- ``fields``: field names, labels, colormaps, fixed colours and the one font (``STYLE``); the values a
  field colours; the one colour-range rule (``colour_limits``: frames' ``ColourRange``, sheets and
  mirrors; the rule is in its docstring).
- ``frame``: the Taichi ``Rasteriser``, the ``FrameComposer`` (chrome, raster, time stamp), the
  PNG and MP4 writers.
- ``figures``: the matplotlib figure path (``draw_particles``, ``snapshot_sheet``,
  ``field_panels``, ``save_figure``; ``new_figure``, ``legend_outside``, ``add_colorbar`` for every
  figure of the package).
- ``run``: ``RunRenderer``, the frames' view (``frame_extent``: where the bodies are), loading
  snapshots and states, ``render_run_dir``, ``frame_cost``.
"""
from ..output import flatten_state, unflatten_state
from .fields import (BACKGROUND, CLAMP_GREY, CLASS_COLOURS, CLASS_NAMES, DISC_RADIUS, FIELD_CMAPS,
                     FIELD_LABELS, FLUID_FLAT, FONT, SIGNED_FIELDS, SOLID_FLAT, STYLE, WALL_GREY, ZONE_TINT,
                     ColourRange, class_legend_handles, cmap_lut, colour_limits, coloured_values, damping_bands,
                     field_values, nice_ceil, physical_range, physical_scale, range_top, resolve_field, snapshots_limits, unit_scale,
                     use_style)
from .figures import (add_colorbar, draw_particles, field_panels, legend_outside, new_figure, save_figure,
                      shared_limits, snapshot_sheet)
from .frame import FrameComposer, Rasteriser, VideoWriter, particle_count, png_bytes, write_png
from .run import (RunRenderer, frame_cost, frame_extent, layout_snapshot, load_snapshots, load_state,
                  outside, render_run_dir)

__all__ = [
    "BACKGROUND", "CLAMP_GREY", "CLASS_COLOURS", "CLASS_NAMES", "DISC_RADIUS", "FIELD_CMAPS",
    "FIELD_LABELS", "FLUID_FLAT", "FONT", "SIGNED_FIELDS", "SOLID_FLAT", "STYLE", "WALL_GREY", "ZONE_TINT",
    "ColourRange", "damping_bands",
    "class_legend_handles", "cmap_lut", "colour_limits", "coloured_values", "field_values", "nice_ceil",
    "physical_range", "physical_scale", "range_top", "resolve_field", "snapshots_limits", "unit_scale", "use_style",
    "add_colorbar", "draw_particles", "field_panels", "legend_outside", "new_figure", "save_figure",
    "shared_limits", "snapshot_sheet",
    "FrameComposer", "Rasteriser", "VideoWriter", "particle_count", "png_bytes", "write_png",
    "RunRenderer", "frame_cost", "frame_extent", "layout_snapshot", "load_snapshots", "load_state", "outside",
    "render_run_dir",
    "flatten_state", "unflatten_state",
]
