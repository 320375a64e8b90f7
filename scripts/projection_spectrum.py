"""Eigenvalues of the ISPH projection's divergence map at one state of a fluid scene (a diagnostic).

One projection step maps the divergence of u* to the divergence after the correction,
``div' = (I + D G A^-1) div`` (A: the PPE operator, -lap; D: the corrected divergence of eq. [17]
with the walls' free-slip u*; G: the pressure gradient of the correction). The step damps every
divergence mode only if the eigenvalues lie in (-1, 1]; an eigenvalue below -1 is a pressure field
that flips sign from step to step and grows (the period-2 flip-flop that ended the elastic gate and,
without shifting, the dam break). The operators are rebuilt here densely in numpy from the solver's
own state (positions, classes, correction matrices, extra diagonal), so this is an independent
check of the Taichi kernels' algebra, for a few thousand particles.

    python scripts/projection_spectrum.py scenes/dam_break.yaml 0.14 --set shifting.scheme=none
    python scripts/projection_spectrum.py scenes/dam_break.yaml 0.14 --kappa 1.0 --no-correction

``--kappa`` weights the ``P_a sum_b V grad W_ab`` self term of the gradient (2: symmetric form,
eqs. [8, 10]; 0: difference form, eq. [7]); ``--no-correction`` uses L = I in the divergence.
"""
import argparse

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene")
    ap.add_argument("time", type=float, help="simulated time of the state (one more step is taken)")
    ap.add_argument("--set", action="append", default=[], help="scene override key=value")
    ap.add_argument("--kappa", type=float, default=2.0)
    ap.add_argument("--no-correction", action="store_true")
    a = ap.parse_args()

    import taichi as ti
    ti.init(arch=ti.cpu, default_fp=ti.f64)
    from taichi_fsi.fluid import Kind, PClass
    from taichi_fsi.simulation import Simulation
    from taichi_fsi.sph_kernel import SUPPORT, dw_dr_np, w_np

    sim = Simulation.from_scene(a.scene, overrides=a.set, render=False)
    if a.time > 0:
        sim.run(until=a.time)
    sim.step()
    f = sim.fluid
    n = f.n
    get = lambda k: getattr(f, k).to_numpy()[:n]  # noqa: E731
    x, kind, cls, L, nb, dshift = get("xs"), get("kind"), get("cls"), get("L"), get("nb"), get("dshift")
    if a.no_correction:
        L = np.broadcast_to(np.eye(2), L.shape).copy()
    V, h, eta2 = f.V, f.h, f.eta2

    rab = x[:, None, :] - x[None, :, :]
    r = np.sqrt((rab ** 2).sum(-1))
    inside = (r > 0) & (r < SUPPORT * h)
    rs = np.where(r > 0, r, 1.0)
    gw = np.where(inside, dw_dr_np(r, h) / rs, 0.0)[..., None] * rab  # grad_a W_ab
    W = np.where(inside, w_np(r, h), 0.0)
    fl = kind == int(Kind.FLUID)
    unk = np.isin(cls, [int(PClass.INTERIOR), int(PClass.BLEND), int(PClass.BOUNDARY)])
    wab = -2.0 * V * (rab * gw).sum(-1) / (r * r + eta2)
    A = -wab * (unk[:, None] & unk[None, :])
    A[np.arange(n), np.arange(n)] = (wab * (cls != int(PClass.IDLE))[None, :]).sum(1) + dshift
    Au = A[np.ix_(unk, unk)]

    fi = np.flatnonzero(fl)
    nf = len(fi)
    S = np.zeros((n, 2, nf, 2))  # velocity each particle shows the divergence, in terms of the fluid's
    S[fi, :, np.arange(nf), :] = np.eye(2)
    for k in np.flatnonzero(~fl):  # boundary: free slip, tangential part = Shepard mean of the fluid
        ws = W[k, fi]
        if ws.sum() > 0:
            T = np.eye(2) - np.outer(nb[k], nb[k])
            S[k] = np.einsum("ij,c->icj", T, ws / ws.sum())
    S = S.reshape(n, 2, 2 * nf)
    gc = np.einsum("aij,abj->abi", L, gw) * ((fl[:, None] | fl[None, :]) & inside)[..., None] * V
    D = (np.einsum("abi,bic->ac", gc, S) - np.einsum("abi,aic->ac", gc, S))[unk]
    G = V * gw[fl].transpose(0, 2, 1).copy()  # (nf, 2, n): coefficient of P_b
    G[np.arange(nf), :, fi] += (a.kappa - 1.0) * V * gw[fl].sum(1)
    G = G.reshape(2 * nf, n)[:, unk]
    M = np.eye(Au.shape[0]) + D @ G @ np.linalg.inv(Au)
    ev, vec = np.linalg.eig(M)
    k = np.argmin(ev.real)
    ui = np.flatnonzero(unk)
    top = ui[np.argsort(-np.abs(vec[:, k]))[:5]]
    print(f"t = {sim.t:.5f} s, {unk.sum()} unknowns: eigenvalues of I + D G A^-1 in "
          f"[{ev.real.min():.3f}, {ev.real.max():.3f}], |.| max {np.abs(ev).max():.3f}, "
          f"{int((ev.real < -1).sum())} below -1")
    print(f"most negative mode {ev[k].real:.3f} lives at", ", ".join(f"({p[0]:.4f}, {p[1]:.4f})" for p in x[top]))


if __name__ == "__main__":
    main()
