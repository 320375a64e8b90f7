"""Solid materials: pure ``@ti.func`` of the deformation gradient F (METHOD.md 4, eqs. [35-39]).

``cauchy_stress`` / ``pk1_stress``: the plane-strain Hooke law on the Euler-Almansi strain
(``material.model: hooke_almansi``); ``svk_pk1_stress`` / ``svk_cauchy_stress``: the hyperelastic
Saint Venant-Kirchhoff law (``saint_venant_kirchhoff``); ``material_pk1`` / ``material_cauchy`` pick one
by its index in ``MODELS``; ``strain_energy`` is the stored energy per reference volume.
"""
import taichi as ti


# ---- material: plane-strain Hooke law on the Euler-Almansi strain ----------------------------------
@ti.func
def green_lagrange(F):
    """E = (F^T F - I) / 2 = (L + L^T + L^T L) / 2 with L = F - I  (eq. [39])."""
    return 0.5 * (F.transpose() @ F - ti.Matrix.identity(float, 2))


@ti.func
def cauchy_stress(F, lam, mu):
    """sigma = lam tr(e) I + 2 mu e, e = F^-T E F^-1 the Euler-Almansi strain (eqs. [37, 38])."""
    Finv = F.inverse()
    e = Finv.transpose() @ green_lagrange(F) @ Finv
    return lam * e.trace() * ti.Matrix.identity(float, 2) + 2.0 * mu * e


@ti.func
def pk1_stress(F, lam, mu):
    """First Piola-Kirchhoff stress P = J sigma F^-T  (eq. [35], standard convention)."""
    return F.determinant() * cauchy_stress(F, lam, mu) @ F.inverse().transpose()


@ti.func
def svk_pk1_stress(F, lam, mu):
    """Saint Venant-Kirchhoff: P = F S, S = lam tr(E) I + 2 mu E (hyperelastic, energy below)."""
    E = green_lagrange(F)
    return F @ (lam * E.trace() * ti.Matrix.identity(float, 2) + 2.0 * mu * E)


@ti.func
def svk_cauchy_stress(F, lam, mu):
    """sigma = P F^T / J for the Saint Venant-Kirchhoff law."""
    return svk_pk1_stress(F, lam, mu) @ F.transpose() / F.determinant()


MODELS = ("hooke_almansi", "saint_venant_kirchhoff")  # Material.model -> index in the kernels


@ti.func
def material_pk1(model, F, lam, mu):
    P = ti.Matrix.zero(float, 2, 2)
    if model == 0:
        P = pk1_stress(F, lam, mu)
    else:
        P = svk_pk1_stress(F, lam, mu)
    return P


@ti.func
def material_cauchy(model, F, lam, mu):
    s = ti.Matrix.zero(float, 2, 2)
    if model == 0:
        s = cauchy_stress(F, lam, mu)
    else:
        s = svk_cauchy_stress(F, lam, mu)
    return s


@ti.func
def strain_energy(F, lam, mu):
    """Stored energy per reference volume, lam/2 tr(E)^2 + mu E:E (Saint Venant-Kirchhoff; the
    Hooke law above has this energy to second order in the strain)."""
    E = green_lagrange(F)
    return 0.5 * lam * E.trace() ** 2 + mu * (E * E).sum()

