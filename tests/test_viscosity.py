"""The intermediate velocity's viscous terms (METHOD.md 2, eqs. [3, 11, 16]) against analytic fields."""
import numpy as np

from taichi_fsi.config import build_scene
from taichi_fsi.geometry import fluid_layout, wall_layout

N = 16


def _block(turbulence):
    raw = {"name": "block", "domain": {"min": [-0.5, -0.5], "max": [1.5, 1.5]},
           "resolution": {"dx": 1.0 / N}, "time": {"end": 1.0}, "gravity": [0.0, 0.0],
           "fluids": {"w": {"shape": {"box": {"min": [0, 0], "max": [1, 1]}}, "initial_pressure": "zero",
                            "dynamic_viscosity": 1.0e-3}},
           "shifting": {"scheme": "none"}, "fluid_solver": {"turbulence": turbulence}}
    from taichi_fsi.fluid import FluidSolver
    cfg = build_scene(raw)
    return FluidSolver(cfg, fluid_layout(cfg), wall_layout(cfg))


def _set_velocity(fs, field):
    x = fs.ps.x.to_numpy()
    fs.ps.v.from_numpy(field(x))
    return x[:fs.n]


def test_the_smagorinsky_eddy_viscosity_of_a_uniform_shear_is_z_h_squared_times_the_shear_rate():
    """u = (gamma y, 0): S = [[0, gamma/2], [gamma/2, 0]], so nu_t = (z h)^2 sqrt(2 S:S) = (z h)^2 gamma,
    read through the corrected velocity gradient of the geometry pass (exact for a linear field
    wherever the correction matrix is invertible); the second pass's u* of a linear field is u itself
    (lap u = 0 with a uniform nu_t), which the interior particles must reproduce."""
    gamma, z = 3.0, 0.2
    fs = _block({"model": "smagorinsky", "z": z})
    x = _set_velocity(fs, lambda x: np.stack([gamma * x[:, 1], np.zeros(len(x))], axis=1))
    fs.surface.geometry(1e-3)
    fs.visc.turbulent_predict(1e-3)
    h = fs.ps.h
    nu_t = fs.visc.nu_t.to_numpy()[:fs.n]
    inner = np.all((x > 2.5 * h) & (x < 1.0 - 2.5 * h), axis=1)
    assert inner.sum() > 10
    np.testing.assert_allclose(nu_t[inner], (z * h) ** 2 * gamma, rtol=1e-9)
    assert float(fs.visc.nu_t_top[None]) >= (z * h) ** 2 * gamma * (1 - 1e-9)
    us = fs.visc.us.to_numpy()[:fs.n]
    np.testing.assert_allclose(us[inner, 0], gamma * x[inner, 1], rtol=0, atol=1e-10 * gamma)


def test_the_morris_term_of_a_parabolic_flow_is_its_analytic_laplacian():
    """u = (y^2, 0): lap u = (2, 0); the laminar u* of the geometry pass, (u* - u) / (dt nu),
    reads that at interior particles of the lattice within a few per cent (Morris' Laplacian is second
    order on a lattice), and its sign and size would be off for a wrong factor or sign."""
    fs = _block({"model": "none"})
    x = _set_velocity(fs, lambda x: np.stack([x[:, 1] ** 2, np.zeros(len(x))], axis=1))
    dt = 1e-3
    fs.surface.geometry(dt)
    h = fs.ps.h
    us = fs.visc.us.to_numpy()[:fs.n]
    lap = (us[:, 0] - x[:, 1] ** 2) / (dt * fs.visc.nu)
    inner = np.all((x > 2.5 * h) & (x < 1.0 - 2.5 * h), axis=1)
    np.testing.assert_allclose(lap[inner], 2.0, rtol=0.05)
    assert np.abs(us[inner, 1]).max() < 1e-9
