"""The SPH kernel: 2D cubic B-spline with support 2h (METHOD.md section 1, eq. [5]).

    W(q) = a_d (2/3 - q^2 + q^3/2)   0 <= q < 1
         = a_d (2 - q)^3 / 6          1 <= q < 2
         = 0                          q >= 2,        q = r / h,  a_d = 15 / (7 pi h^2)

This is the one kernel module of the package: every operator (fluid, solid, shifting, probes)
calls these functions. ``h`` is passed in, so a kernel compiled for a scene captures its own h.
"""
import math

import numpy as np
import taichi as ti

SUPPORT = 2.0  # kernel support radius in units of h


@ti.func
def w(r, h):
    """Kernel value W(r, h) for a distance r >= 0."""
    q = r / h
    a = 15.0 / (7.0 * math.pi * h * h)
    res = 0.0
    if q < 1.0:
        res = a * (2.0 / 3.0 - q * q + 0.5 * q * q * q)
    elif q < 2.0:
        res = a * (2.0 - q) ** 3 / 6.0
    return res


@ti.func
def dw_dr(r, h):
    """dW/dr (<= 0)."""
    q = r / h
    a = 15.0 / (7.0 * math.pi * h * h)
    res = 0.0
    if q < 1.0:
        res = a * (-2.0 * q + 1.5 * q * q) / h
    elif q < 2.0:
        res = -0.5 * a * (2.0 - q) ** 2 / h
    return res


@ti.func
def grad_w(rab, h):
    """grad_a W(|r_a - r_b|, h) for rab = r_a - r_b (zero at r = 0)."""
    r = rab.norm()
    g = ti.Vector.zero(float, 2)
    if r > 1e-12 * h:
        g = dw_dr(r, h) / r * rab
    return g


@ti.func
def r_dw_dr(r, h):
    """r dW/dr (<= 0), the pair weight of the SPH Laplacian (rab . grad W = r dW/dr) without the
    division by r: one branch on q and no division where h is a compile-time constant."""
    q = r * (1.0 / h)
    a = 15.0 / (7.0 * math.pi * h * h)
    res = 0.0
    if q < 1.0:
        res = a * q * q * (1.5 * q - 2.0)
    elif q < 2.0:
        res = -0.5 * a * q * (2.0 - q) ** 2
    return res


# numpy twins, for set-up constants and tests (not used in the time loop)
def dw_dr_np(r, h):
    q = np.asarray(r, dtype=float) / h
    a = 15.0 / (7.0 * math.pi * h * h)
    return np.where(q < 1.0, a * (-2.0 * q + 1.5 * q * q) / h,
                    np.where(q < 2.0, -0.5 * a * np.clip(2.0 - q, 0, None) ** 2 / h, 0.0))


def w_np(r, h):
    q = np.asarray(r, dtype=float) / h
    a = 15.0 / (7.0 * math.pi * h * h)
    return np.where(q < 1.0, a * (2.0 / 3.0 - q ** 2 + 0.5 * q ** 3),
                    np.where(q < 2.0, a * np.clip(2.0 - q, 0, None) ** 3 / 6.0, 0.0))


@ti.func
def inverse_or_identity(m, det_min):
    """Inverse of a 2x2 correction moment matrix, or the identity where |det m| < det_min
    (splashed or sparse particles; METHOD.md section 1).

    With M_a = sum_b V_b grad W_ab (x) (r_b - r_a) (outer product u v^T), the corrected gradient
    grad W^c_ab = M_a^-1 grad W_ab makes sum_b V_b (f_b - f_a) grad W^c_ab exact for linear f
    (eqs. [13, 14])."""
    res = ti.Matrix.identity(float, 2)
    d = m.determinant()
    if ti.abs(d) >= det_min:
        res = ti.Matrix([[m[1, 1], -m[0, 1]], [-m[1, 0], m[0, 0]]], float) / d
    return res
