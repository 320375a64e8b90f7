"""The project's benchmarks and the bounds it holds each to: ``BENCHMARKS`` (scene, reference, bounds, the
quick run's overrides, the perturbed starts), ``judge`` (a run's metrics against them) and ``value_text``
(a metric as a person reads it). ``taichi-fsi validate`` runs them (:mod:`taichi_fsi.validate`), ``taichi-fsi
run`` judges a shipped benchmark scene by them, and ``stress`` and ``validate --ablations`` reuse ``Bound``."""
import math
from dataclasses import dataclass
from typing import Optional, Tuple

@dataclass(frozen=True)
class Bound:
    """One metric against its bound: lo <= value <= hi (``absolute``: |value| <= hi); neither: shown only."""
    metric: str
    what: str
    hi: Optional[float] = None
    lo: Optional[float] = None
    absolute: bool = False
    scale: float = 1.0  # display factor (100: per cent, 1000: mm)
    unit: str = ""

    @property
    def bounded(self):
        return self.hi is not None or self.lo is not None

    def judge(self, metrics):
        v = metrics.get(self.metric)
        if not self.bounded:
            return v, "shown"
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            return v, "no value"
        x = abs(v) if self.absolute else v
        ok = (self.hi is None or x <= self.hi) and (self.lo is None or x >= self.lo)
        return v, "pass" if ok else "falls short"

    def text(self):
        s = self.scale
        if not self.bounded:
            return "(shown, no bound)"
        if self.lo is not None and self.hi is not None:
            return f"{self.lo * s:g} to {self.hi * s:g}{self.unit}"
        if self.absolute:
            return f"within ±{self.hi * s:g}{self.unit}"
        return f"<= {self.hi * s:g}{self.unit}" if self.hi is not None else f">= {self.lo * s:g}{self.unit}"


@dataclass(frozen=True)
class Benchmark:
    name: str
    scene: str
    reference: str
    bounds: Tuple[Bound, ...]
    overrides: Tuple[str, ...] = ()
    quick: Tuple[str, ...] = ()  # overrides of the --quick run (coarse resolution)
    quick_end: Optional[float] = None
    note: str = ""
    perturbed: Tuple[Tuple[str, ...], ...] = ()  # override sets of the perturbed runs (full validate only)


PCT, MM = 100.0, 1000.0
JITTERED = tuple(("fluids.water.jitter=0.001", f"fluids.water.jitter_seed={seed}") for seed in (1, 2, 3, 4))
GATE_BOUNDS = (Bound("max_ux", "gate tip: peak horizontal displacement", scale=MM, unit=" mm"),
               Bound("max_ux_error", "gate tip: peak horizontal displacement against the experiment's 46.4 mm",
                     hi=0.15, absolute=True, scale=PCT, unit=" %"),
               Bound("ux_rms_error", "gate tip: ux RMS against the experiment", hi=0.011, scale=MM, unit=" mm"),
               Bound("uy_rms_error", "gate tip: uy RMS against the experiment", scale=MM, unit=" mm"))
GATE_QUICK = ("resolution.dx=0.003", "resolution.solid_dx=0.00125")  # coarser water (0.004 m) goes unstable at its first steps
WAVE_BOUNDS = (Bound("wave_height_error", "wave height at the gauge against Biesel's linear wave-maker theory", hi=0.10,
                     absolute=True, scale=PCT, unit=" %"),
               Bound("wave_height", "wave height at the gauge", scale=MM, unit=" mm"),
               Bound("wave_height_biesel", "Biesel's wave height", scale=MM, unit=" mm"),
               Bound("kd", "kd, k from the linear dispersion relation"))
WAVE_QUICK = ("resolution.dx=0.015",)  # the tank's 3 layers inside the domain's 5 cm margin

FLOAT_BOUNDS = (Bound("draft_error", "mean draft over the last second against rho_s / rho_f x its height", hi=0.05,
                      absolute=True, scale=PCT, unit=" %"),
                Bound("tilt_max_deg", "largest tilt of the bottom face over the last second", hi=2.0, unit=" deg"),
                Bound("load_error", "mean vertical fluid load over the last second against the weight", hi=0.05,
                      absolute=True, scale=PCT, unit=" %"),
                Bound("bob_amplitude", "the bob over the last second: max - min draft", scale=MM, unit=" mm"),
                Bound("bob_period", "the bob's period over the last second", unit=" s"),
                Bound("draft_error_periods", "mean draft over the whole bob periods of the last second against "
                      "rho_s / rho_f x its height", scale=PCT, unit=" %"))
FLOAT_QUICK = ("resolution.dx=0.01",)  # the block 10 spacings tall, its draft 5
SINK_BOUNDS = (Bound("penetration_max", "the deepest the bottom face went below the floor over the run, in solid "
                     "spacings (over 1/2: a particle's centre through the floor's face)", hi=0.5),
               Bound("rest_motion", "the block's largest displacement over the rest (found from the run: its speed "
                     "under 1 % of its peak to the end)", hi=1.0e-3, scale=MM, unit=" mm"),
               Bound("rest_gap", "the bottom face's mean height over the floor at rest, in solid spacings (theory: 0)",
                     hi=0.1, absolute=True),
               Bound("wall_penetration_checks", "the stability checks that found a fluid particle through the "
                     "floor's first row (one squeezed out under the landing block)", hi=0),
               Bound("rest_start", "the rest's start", unit=" s"),
               Bound("rest_window", "the rest's length", unit=" s"),
               Bound("t_land", "the landing (the face within 0.1 solid spacing of the floor)", unit=" s"),
               Bound("sink_speed_max", "the peak sinking speed", unit=" m/s"),
               Bound("rest_tilt_deg", "the bottom face's largest tilt at rest", unit=" deg"))
PLATE_BOUNDS = (Bound("deflection_error", "mid-span static deflection (the last third's mean) against clamped-clamped "
                      "plate theory q L^4 / (384 D), plane strain", hi=0.05, absolute=True, scale=PCT, unit=" %"),
                Bound("deflection_error_timoshenko", "the same against the theory with Timoshenko's shear, + q L^2 / "
                      "(8 kappa G t)", hi=0.05, absolute=True, scale=PCT, unit=" %"),
                Bound("swing", "the deflection's swing over the last third (max - min), over the deflection: settled",
                      hi=0.02, scale=PCT, unit=" %"),
                Bound("deflection", "mid-span deflection", scale=MM, unit=" mm"),
                Bound("w_bending", "q L^4 / (384 D)", scale=MM, unit=" mm"),
                Bound("shear_fraction", "what Timoshenko's shear adds, over the bending deflection", scale=PCT, unit=" %"),
                Bound("load_error", "the water's mean vertical load over the last third against its weight rho_f g H L",
                      scale=PCT, unit=" %"),
                Bound("deflection_error_periods", "the deflection over the whole periods of the swing left in the last "
                      "third against q L^4 / (384 D)", scale=PCT, unit=" %"))


def _flap(period):
    """The wave maker's flap: hinged on the floor at the paddle's face, twice the piston's stroke at the water
    line (S / d = 0.1): the flap sweeps half the piston's volume (Biesel's H / S 0.53 against 0.98 at kd = 1),
    so the two make the same wave height, about one particle spacing."""
    return f"walls.paddle.motion={{rotation: {{center: [0.05, 0.0], amplitude: 0.05, period: {period}}}}}"


def _wave_makers():
    out = []
    for paddle in ("piston", "flap"):
        for period in (1.0, 0.8):
            over = (() if period == 1.0 else (f"walls.paddle.motion.sinusoid.period={period}",)) if paddle == "piston" \
                else (_flap(period),)
            out.append(Benchmark(f"wave_maker_{paddle}_T{period}", "wave_maker",
                                 f"Biesel's transfer function for a {paddle} (linear wave-maker theory), T = {period} s",
                                 WAVE_BOUNDS, overrides=over, quick=WAVE_QUICK))
    return tuple(out)


BENCHMARKS = (
    Benchmark("oscillating_plate", "oscillating_plate", "thin-plate theory (paper Table 1)",
              (Bound("period_error", "period against thin-plate theory", hi=0.025, absolute=True, scale=PCT, unit=" %"),
               Bound("amplitude_error", "first amplitude against theory", hi=0.035, absolute=True, scale=PCT, unit=" %"),
               Bound("energy_drift", "total energy drift", hi=0.05, absolute=True, scale=PCT, unit=" %")),
              quick=("resolution.dx=0.004", "solids.plate.clamp.box.min=[-0.012,-0.01]"), quick_end=0.6),
    Benchmark("hydrostatic", "hydrostatic", "rho g depth (still water)",
              (Bound("p_bottom_error", "bottom pressure against rho g depth after the run", hi=0.02, absolute=True,
                     scale=PCT, unit=" %"),
               Bound("max_speed_run_over_sqrt_gH", "largest fluid speed over the run, over sqrt(g depth)", hi=0.01,
                     scale=PCT, unit=" %"),
               Bound("particles_lost", "particles lost", hi=0)),
              quick=("resolution.dx=0.02",), quick_end=1.0),
    Benchmark("standing_wave", "standing_wave", "linear theory of a first-mode standing wave (free, closed tank)",
              (Bound("period_error", "period against omega^2 = g k tanh(k d)", hi=0.01, absolute=True, scale=PCT,
                     unit=" %"),
               Bound("amplitude_max_ratio", "the first mode's largest half-cycle amplitude over a (no energy gained)",
                     hi=1.05),
               Bound("amplitude_min_ratio", "the first mode's smallest half-cycle amplitude over a (little lost)",
                     lo=0.8)),
              quick=("resolution.dx=0.02",), quick_end=1.5),
    Benchmark("dam_break", "dam_break", "Koshizuka & Oka 1996 MPS (the same instantaneous release); "
              "the experiments (Martin & Moyce 1952, Koshizuka & Oka 1996) in the figure",
              (Bound("front_rms_error_koshizuka_oka1996_front_mps_numerical", "surge front against Koshizuka & Oka's MPS",
                     hi=0.03, scale=PCT, unit=" %"),
               Bound("front_rms_error", "surge front against the experiment (gate-released: lags the release)",
                     scale=PCT, unit=" %")),
              quick=("resolution.dx=0.0073",), quick_end=0.3),
    Benchmark("dam_break_gate", "dam_break_gate", "the dam break released by a gate lifted by Sun et al. 2019's "
              "law: the experiments (Koshizuka & Oka 1996, Martin & Moyce 1952)",
              (Bound("front_rms_error", "surge front against Koshizuka & Oka's experiment", hi=0.05, scale=PCT, unit=" %"),
               Bound("front_rms_error_martin_moyce1952_front_n2_a2.25in", "surge front against Martin & Moyce "
                     "(a = 2.25 in)", hi=0.05, scale=PCT, unit=" %"),
               Bound("front_rms_error_koshizuka_oka1996_front_mps_numerical", "surge front against Koshizuka & Oka's "
                     "MPS (an instantaneous release)", scale=PCT, unit=" %")),
              quick=("resolution.dx=0.0073",), quick_end=0.3),
    Benchmark("dam_break_lobovsky", "dam_break_lobovsky",
              "De Courcy et al. 2024, 2D incompressible delta-SPH at H/dx = 400 (the converged 2D solution); "
              "Lobovsky et al. 2014 (the 3D experiment)",
              (Bound("impact_T_error_p1", "first impact at sensor 1, t sqrt(g/H), against the experiment's 2.44",
                     hi=0.1, absolute=True),)
              + tuple(Bound(f"level_error_2d_{p}", f"quasi-static level at sensor {p[1]} against the 2D solution",
                            hi=0.10, absolute=True, scale=PCT, unit=" %") for p in ("p1", "p2", "p3", "p4"))
              + tuple(Bound(f"noise_{p}", f"pressure noise at sensor {p[1]} (p / rho g H)", hi=0.063)
                      for p in ("p1", "p2", "p3"))
              + tuple(Bound(f"level_error_{p}", f"quasi-static level at sensor {p[1]} against the 3D experiment",
                            scale=PCT, unit=" %") for p in ("p1", "p2", "p3", "p4")),
              quick=("resolution.dx=0.015",), quick_end=1.1,
              note="The 2D model lies 40-50 % over the 3D experiment's quasi-static levels at sensors 1-3: the "
                   "levels are bounded against the converged 2D solution and shown against the experiment."),
    Benchmark("dam_break_lobovsky_gate", "dam_break_lobovsky_gate",
              "Lobovsky et al. 2014 (the experiment), the column released by a gate lifted by Sun et al. 2019's law",
              (Bound("impact_T_error_p1", "first impact at sensor 1, t sqrt(g/H), against the experiment's 2.44",
                     hi=0.1, absolute=True),
               Bound("impact_T_p1", "first impact at sensor 1, t sqrt(g/H)")),
              quick=("resolution.dx=0.015",), quick_end=1.1),
    Benchmark("elastic_gate", "dam_break_elastic_gate", "Antoci et al. 2007 (experiment; published SPH curves)",
              GATE_BOUNDS, quick=GATE_QUICK, quick_end=0.15, perturbed=JITTERED),
    Benchmark("elastic_gate_E10", "dam_break_elastic_gate", "as the gate, E = 10 MPa (the modulus other codes use)",
              GATE_BOUNDS, overrides=("solids.gate.material.youngs_modulus=10.0e6",),
              quick=GATE_QUICK, quick_end=0.15),
    Benchmark("elastic_gate_E7.8", "dam_break_elastic_gate", "as the gate, E = 7.8 MPa (the modulus other codes use)",
              GATE_BOUNDS, overrides=("solids.gate.material.youngs_modulus=7.8e6",),
              quick=GATE_QUICK, quick_end=0.15),
    Benchmark("elastic_baffle", "elastic_baffle", "published spread of the first peak (Walhorn 2005, Idelsohn 2008, ...)",
              (Bound("max_ux", "obstacle tip: first peak displacement", lo=0.041, hi=0.049, scale=MM, unit=" mm"),
               Bound("t_max_ux", "time of that peak", lo=0.22, hi=0.26, unit=" s")),
              quick=("resolution.dx=0.006", "resolution.solid_dx=0.003"), quick_end=0.3, perturbed=JITTERED),
    Benchmark("floating_block_E5", "floating_block", "Archimedes: a free block of half water's density released "
              "5 mm above still water (a tank with absorbing ends) floats at the draft rho_s / rho_f of its height, the "
              "water carrying its weight",
              FLOAT_BOUNDS, quick=FLOAT_QUICK, quick_end=1.0),
    Benchmark("floating_block_E0.5", "floating_block", "as the floating block, E = 0.5 MPa (the soft block)",
              FLOAT_BOUNDS, overrides=("solids.block.material.youngs_modulus=0.5e6",), quick=FLOAT_QUICK, quick_end=1.0),
    Benchmark("sinking_block", "sinking_block", "a free block of 1.5 times water's density released under still "
              "water sinks, lands and rests on the floor: its bottom face on the floor's face, no particle through it",
              SINK_BOUNDS, quick=("resolution.dx=0.008", "resolution.solid_dx=0.004"), quick_end=0.6),
    Benchmark("hydrostatic_plate", "hydrostatic_plate", "an elastic tank floor: a plate clamped at both ends under "
              "still water (after Fourey et al. 2017) settles at the clamped-clamped plate's static deflection under the "
              "water's weight and its own",
              PLATE_BOUNDS, quick=("resolution.solid_dx=0.002",), quick_end=0.15),  # the plate 4 particles thick

) + _wave_makers()

def benchmark_of_scene(scene: str) -> Optional[Benchmark]:
    """The benchmark that runs SCENE (a scene name) as shipped: the first one without overrides of its own,
    else the first that runs it; None for a scene the validation does not run."""
    runs = [b for b in BENCHMARKS if b.scene == scene]
    return next((b for b in runs if not b.overrides), runs[0] if runs else None)


def judge(b: Benchmark, metrics, ran_through=True):
    """Each bound of benchmark B against METRICS: [{metric, what, value, bound, scale, unit, status,
    bounded}], status pass | falls short | no value | shown (no bound) | not run through."""
    out = []
    for bd in b.bounds:
        v, st = bd.judge(metrics)
        if not ran_through and bd.bounded:
            st = "not run through"
        out.append({"metric": bd.metric, "what": bd.what, "value": v, "bound": bd.text(),
                    "scale": bd.scale, "unit": bd.unit, "status": st, "bounded": bd.bounded})
    return out


def value_text(v, scale=1.0, unit="", digits=3):
    """A metric as a person reads it: in its display unit, DIGITS significant digits (ints as they are)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return "n/a" if v is None else str(v)
    if isinstance(v, int) and scale == 1.0:
        return f"{v}{unit}"
    if not math.isfinite(v):
        return f"{v}{unit}"
    x = v * scale
    return f"{0.0 if x == 0 else x:.{digits}g}{unit}"
