"""Benchmark metrics, computed after a run from probes.csv columns and the scene's own parameters.

``compute_metrics(cfg, probes, sim)`` dispatches on ``cfg.benchmark``; each benchmark registers
one function here. Theory values are computed from the scene, never typed in.
"""
import numpy as np

METRICS = {}


def register(name):
    def deco(fn):
        METRICS[name] = fn
        return fn
    return deco


def compute_metrics(cfg, probes, sim=None):
    out = {}
    if probes and len(probes.get("t", [])):
        t = probes["t"]
        out["probe_samples"] = int(len(t))
    fn = METRICS.get(cfg.benchmark)
    if fn is not None:
        out.update(fn(cfg, probes, sim))
    return out
