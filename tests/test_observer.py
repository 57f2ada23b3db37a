"""The disturbance observer of eqs. (5)-(7) against independent references.

The reference plant here is a plain Python integration of eq. (1) with the
damping at the new velocity (the discretisation MuJoCo's implicit integrator
uses); the reference estimate is scipy's ZOH discretisation of L/(s + L)
(eq. 34) applied to the true force.
"""

import math

import numpy as np
import pytest
from conftest import zoh_lowpass

from mj_teleop.observer import ForceObserver


def simulate_plant(m, c, dt, u_fn, f, sign, m_obs=None, c_obs=None, L=12.0):
    """Integrate m dv/dt + c v = u + sign*f (eq. 1, or eq. 2 with sign = -1) and run the DOB."""
    obs = ForceObserver(m if m_obs is None else m_obs, c if c_obs is None else c_obs, L, dt,
                        side=+1.0 if sign > 0 else -1.0)
    v = 0.0
    est = np.empty(len(f))
    for k in range(len(f)):
        est[k] = obs.f_hat
        u = u_fn(k, v)
        v_new = (m * v + dt * (u + sign * f[k])) / (m + dt * c)
        obs.update(v, v_new, u)
        v = v_new
    return est


@pytest.mark.parametrize("sign", [+1, -1])
def test_estimate_is_the_zoh_first_order_filter_of_the_true_force(sign):
    dt, m, c, L = 1e-3, 0.0018, 0.002, 12.0
    t = np.arange(5000) * dt
    rng = np.random.default_rng(1)
    f = 0.3 * np.sin(2 * np.pi * 0.7 * t) + 0.1 * (t > 1.2) + 0.02 * rng.normal(size=len(t))

    def u_fn(k, v):
        return -0.5 * v + 0.05 * math.cos(3 * k * dt)

    est = simulate_plant(m, c, dt, u_fn, f, sign, L=L)
    ref = zoh_lowpass(f, L, dt)
    np.testing.assert_allclose(est, ref, rtol=0, atol=1e-12 * np.abs(f).max() * 1e3)


def test_constant_force_is_estimated_exactly_in_the_limit_eq_13():
    dt, m, c, L = 1e-3, 0.0018, 0.002, 12.0
    f = np.full(3000, 0.4)
    est = simulate_plant(m, c, dt, lambda k, v: -0.45 * v, f, +1, L=L)
    # e_k = f (e^{-L dt})^k: exponential convergence at rate L (eq. 9 with f' = 0).
    k = np.arange(3000)
    # atol: the round-off floor of z (a few tens of ulp of 0.4).
    np.testing.assert_allclose(0.4 - est, 0.4 * np.exp(-L * dt * k), rtol=1e-9, atol=1e-14)


def test_model_mismatch_is_seen_as_part_of_the_force():
    """With nominal m̂, ĉ the observer estimates f + (m̂ - m) ẍ + (ĉ - c) ẋ, filtered."""
    dt, m, c, L = 1e-3, 0.0018, 0.002, 12.0
    n = 4000
    f = np.zeros(n)
    m_hat, c_hat = 1.5 * m, 3 * c


    def u_fn(k, v):
        return 0.02 * math.sin(2 * k * dt)

    est = simulate_plant(m, c, dt, u_fn, f, +1, m_obs=m_hat, c_obs=c_hat, L=L)
    # Reconstruct the lumped disturbance from the same plant, independently.
    v = 0.0
    lumped = np.empty(n)
    for k in range(n):
        u = u_fn(k, v)
        v_new = (m * v + dt * u) / (m + dt * c)
        lumped[k] = (m_hat - m) * (v_new - v) / dt + (c_hat - c) * v_new
        v = v_new
    np.testing.assert_allclose(est, zoh_lowpass(lumped, L, dt), atol=1e-12)


def test_acceleration_free_form_tends_to_eq_7():
    """As dt → 0 the discrete update approaches ż = -L z + L (c ẋ - u - L m ẋ) (eq. 7)."""
    m, c, L = 0.0018, 0.002, 12.0
    v, u, z0 = 0.3, 0.1, 0.05
    rates = []
    for dt in (1e-3, 1e-5):
        obs = ForceObserver(m, c, L, dt)
        obs.z = z0
        obs.update(v, v, u)  # constant velocity over the step
        rates.append((obs.z - z0) / dt)
    exact = -L * z0 + L * (c * v - u - L * m * v)
    assert abs(rates[1] - exact) < 1e-3 * abs(exact)
    assert abs(rates[1] - exact) < abs(rates[0] - exact) / 50


@pytest.mark.parametrize("kwargs", [dict(m=0.0), dict(L=0.0), dict(dt=-1e-3)])
def test_bad_parameters_are_refused(kwargs):
    args = dict(m=0.0018, c=0.002, L=12.0, dt=1e-3) | kwargs
    with pytest.raises(ValueError):
        ForceObserver(**args)
