"""Compiled (numba) kernels of the rotor/stator contact model: right-hand side and integrators.

Only :mod:`rubexp.sim.dynamics` and the benchmark import this module, lazily, so that a
missing numba gives a clear error instead of an import failure of :mod:`rubexp.sim`.

State vector ``y`` (8 reals): rotor ``x, y, vx, vy`` then stator ``x, y, vx, vy`` (m, m/s).
Parameter vector ``p`` (float64), indices ``P_*`` below; the rotor's support stiffness is
``P_KR`` along x and ``P_KRY`` along y (equal on an isotropic rig). The model (paper Eq. 1-2)::

    M_r z_r'' + C_r z_r' + K_r z_r = -F + M_r e (Omega^2 + i Omega') exp(i(phi - beta))
    M_s z_s'' + C_s z_s' + K_s z_s = +F,        F = (N + i T) n,   n = d / |d|,  d = z_r - z_s

Normal force (penalty): ``N = max(0, k_c delta + c_c delta')`` while ``delta = |d| - C > 0``.
Slip velocity of the rotor surface on the stator: ``v_t = Im(conj(n) d') + a Omega``.
Friction, ``friction_mode`` 0 (default, stabilised stick-slip): the tangential force that keeps
the slip velocity relaxing to zero, ``dv_t/dt = -v_t / tau``, clipped to the Coulomb cone::

    T = clip(m_rs (R + v_t / tau), -mu N, mu N),   1/m_rs = 1/M_r + 1/M_s

where ``R`` is ``dv_t/dt`` without friction. While the cone is not reached (stick, rolling)
``v_t -> 0`` exactly: no regularisation bias; while slipping ``|T| = mu N`` with the sign of
``v_t``. The price: on the way into stick, while ``|v_t| < tau (mu N / m_rs + |R|)`` (a few
mm/s with the default ``tau``), the slip decays over a few ``tau`` with ``|T| < mu N``.
``friction_mode`` 1: regularised Coulomb ``T = mu N v_t / sqrt(v_t^2 + v_eps^2)``
(kept for the benchmark, which measures its bias).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

P_MR, P_CR, P_KR, P_MS, P_CS, P_KS = 0, 1, 2, 3, 4, 5
P_CLEAR, P_RADIUS, P_ECC, P_BETA, P_MU = 6, 7, 8, 9, 10
P_KC, P_CC, P_TAU, P_VEPS, P_MODE, P_STATOR, P_PHI0 = 11, 12, 13, 14, 15, 16, 17
P_KRY = 18
N_PARAMS = 19

TWO_PI = 2.0 * math.pi


@njit(cache=True)
def speed_at(t: float, kt: np.ndarray, kf: np.ndarray, krev: np.ndarray
             ) -> tuple[float, float, float]:
    """``(Omega rad/s, Omega' rad/s^2, revolutions since the first knot)`` at time ``t``."""
    n = kt.shape[0]
    if t <= kt[0]:
        return TWO_PI * kf[0], 0.0, kf[0] * (t - kt[0])
    if t >= kt[n - 1]:
        return TWO_PI * kf[n - 1], 0.0, krev[n - 1] + kf[n - 1] * (t - kt[n - 1])
    j = np.searchsorted(kt, t, side="right") - 1
    dt = t - kt[j]
    s = (kf[j + 1] - kf[j]) / (kt[j + 1] - kt[j])
    f = kf[j] + s * dt
    return TWO_PI * f, TWO_PI * s, krev[j] + kf[j] * dt + 0.5 * s * dt * dt


@njit(cache=True)
def evaluate(t: float, y: np.ndarray, p: np.ndarray, kt: np.ndarray, kf: np.ndarray,
             krev: np.ndarray, dy: np.ndarray) -> tuple[float, float, float, float]:
    """Fill ``dy`` with the state derivative; return ``(N, T, v_t, Omega)``."""
    mr = p[P_MR]
    ms = p[P_MS]
    om, om_dot, rev = speed_at(t, kt, kf, krev)
    psi = p[P_PHI0] + TWO_PI * rev - p[P_BETA]
    ue = p[P_ECC]
    c_psi = math.cos(psi)
    s_psi = math.sin(psi)
    # unbalance acceleration e (Omega^2 + i Omega') exp(i psi)
    ux = ue * (om * om * c_psi - om_dot * s_psi)
    uy = ue * (om * om * s_psi + om_dot * c_psi)
    xr, yr, vxr, vyr = y[0], y[1], y[2], y[3]
    a0rx = ux - (p[P_CR] * vxr + p[P_KR] * xr) / mr
    a0ry = uy - (p[P_CR] * vyr + p[P_KRY] * yr) / mr
    stator = p[P_STATOR] > 0.5
    if stator:
        xs, ys, vxs, vys = y[4], y[5], y[6], y[7]
        a0sx = -(p[P_CS] * vxs + p[P_KS] * xs) / ms
        a0sy = -(p[P_CS] * vys + p[P_KS] * ys) / ms
        inv_m = 1.0 / mr + 1.0 / ms
    else:
        xs = ys = vxs = vys = 0.0
        a0sx = a0sy = 0.0
        inv_m = 1.0 / mr
    dx = xr - xs
    dyy = yr - ys
    dvx = vxr - vxs
    dvy = vyr - vys
    r = math.sqrt(dx * dx + dyy * dyy)
    surface = p[P_RADIUS] * om
    nn = 0.0
    tt = 0.0
    if r > 0.0:
        nx = dx / r
        ny = dyy / r
        vtc = nx * dvy - ny * dvx
        vt = vtc + surface
        delta = r - p[P_CLEAR]
        if delta > 0.0:
            rdot = nx * dvx + ny * dvy
            nn = p[P_KC] * delta + p[P_CC] * rdot
            if nn < 0.0:
                nn = 0.0
            lim = p[P_MU] * nn
            if p[P_MODE] < 0.5:
                rr = (-(vtc / r) * rdot + nx * (a0ry - a0sy) - ny * (a0rx - a0sx)
                      + p[P_RADIUS] * om_dot)
                tt = (rr + vt / p[P_TAU]) / inv_m
                if tt > lim:
                    tt = lim
                elif tt < -lim:
                    tt = -lim
            else:
                tt = lim * vt / math.sqrt(vt * vt + p[P_VEPS] * p[P_VEPS])
        fx = nn * nx - tt * ny
        fy = nn * ny + tt * nx
    else:
        vt = surface
        fx = 0.0
        fy = 0.0
    dy[0] = vxr
    dy[1] = vyr
    dy[2] = a0rx - fx / mr
    dy[3] = a0ry - fy / mr
    if stator:
        dy[4] = vxs
        dy[5] = vys
        dy[6] = a0sx + fx / ms
        dy[7] = a0sy + fy / ms
    else:
        dy[4] = 0.0
        dy[5] = 0.0
        dy[6] = 0.0
        dy[7] = 0.0
    return nn, tt, vt, om


# Dormand-Prince 5(4) tableau
A21 = 1 / 5
A31, A32 = 3 / 40, 9 / 40
A41, A42, A43 = 44 / 45, -56 / 15, 32 / 9
A51, A52, A53, A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
A61, A62, A63, A64, A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
B1, B3, B4, B5, B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
E1, E3, E4, E5, E6, E7 = (71 / 57600, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525,
                          -1 / 40)
# Shampine's (1986) quartic continuous extension of Dormand-Prince 5(4): the weight of stage s
# at x = (t - t_n) / h is sum_j P[s, j] x^(j + 1)
DENSE_P = np.array([
    [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408,
     701980252875 / 199316789632],
    [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
])


@njit(cache=True)
def integrate(method: int, y0: np.ndarray, t0: float, t_end: float, out_t: np.ndarray,
              p: np.ndarray, kt: np.ndarray, kf: np.ndarray, krev: np.ndarray, rtol: float,
              atol: np.ndarray, h0: float, h_max: float, divergence_m: float
              ) -> tuple[np.ndarray, np.ndarray, int, int, float, int]:
    """Integrate from ``t0`` to ``t_end`` and sample the solution at ``out_t`` (sorted, in
    ``[t0, t_end]``).

    ``method`` 0: adaptive Dormand-Prince 5(4) with error control ``rtol``/``atol``
    (first step ``h0``, at most ``h_max``), output samples from its quartic dense output;
    1: classical RK4 with fixed step ``h0`` (shortened to land on the output times).

    Returns ``(y_end, y_out (n_out, 8), n_steps, n_rejected, h_last, status)``; status 0 ok,
    1 step size underflow, 2 non-finite or diverged state (``|d|`` above ``divergence_m``).
    """
    n = y0.shape[0]
    y = y0.copy()
    y_out = np.empty((out_t.shape[0], n))
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    k5 = np.empty(n)
    k6 = np.empty(n)
    k7 = np.empty(n)
    yt = np.empty(n)
    yn = np.empty(n)
    bw = np.empty(7)
    t = t0
    h = h0
    n_steps = 0
    n_rej = 0
    i_out = 0
    while i_out < out_t.shape[0] and out_t[i_out] <= t:
        y_out[i_out, :] = y
        i_out += 1
    evaluate(t, y, p, kt, kf, krev, k1)
    span = max(abs(t_end), abs(t0), 1.0)
    while t < t_end:
        target = out_t[i_out] if i_out < out_t.shape[0] else t_end
        if method == 1:
            h = h0
        h = min(h, h_max)
        h_prop = h
        land = False
        if method == 0:
            target = t_end  # dopri5 fills the output samples from its dense output
        if t + h >= target - 1e-12 * span:
            h = target - t
            land = True
        if method == 1:
            evaluate(t, y, p, kt, kf, krev, k1)
            for i in range(n):
                yt[i] = y[i] + 0.5 * h * k1[i]
            evaluate(t + 0.5 * h, yt, p, kt, kf, krev, k2)
            for i in range(n):
                yt[i] = y[i] + 0.5 * h * k2[i]
            evaluate(t + 0.5 * h, yt, p, kt, kf, krev, k3)
            for i in range(n):
                yt[i] = y[i] + h * k3[i]
            evaluate(t + h, yt, p, kt, kf, krev, k4)
            for i in range(n):
                y[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            t = target if land else t + h
            n_steps += 1
        else:
            for i in range(n):
                yt[i] = y[i] + h * A21 * k1[i]
            evaluate(t + h / 5, yt, p, kt, kf, krev, k2)
            for i in range(n):
                yt[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i])
            evaluate(t + 3 * h / 10, yt, p, kt, kf, krev, k3)
            for i in range(n):
                yt[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i])
            evaluate(t + 4 * h / 5, yt, p, kt, kf, krev, k4)
            for i in range(n):
                yt[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i])
            evaluate(t + 8 * h / 9, yt, p, kt, kf, krev, k5)
            for i in range(n):
                yt[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i]
                                    + A65 * k5[i])
            evaluate(t + h, yt, p, kt, kf, krev, k6)
            for i in range(n):
                yn[i] = y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i]
                                    + B6 * k6[i])
            evaluate(t + h, yn, p, kt, kf, krev, k7)
            err = 0.0
            for i in range(n):
                e = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i]
                         + E7 * k7[i])
                sc = atol[i] + rtol * max(abs(y[i]), abs(yn[i]))
                err += (e / sc) ** 2
            err = math.sqrt(err / n)
            if not math.isfinite(err):
                err = 1e10
            if err <= 1.0:
                t_new = target if land else t + h
                while i_out < out_t.shape[0] and out_t[i_out] <= t_new:
                    x = (out_t[i_out] - t) / h
                    for s_ in range(7):
                        bw[s_] = x * (DENSE_P[s_, 0] + x * (DENSE_P[s_, 1] + x * (
                            DENSE_P[s_, 2] + x * DENSE_P[s_, 3])))
                    for i in range(n):
                        y_out[i_out, i] = y[i] + h * (
                            bw[0] * k1[i] + bw[2] * k3[i] + bw[3] * k4[i] + bw[4] * k5[i]
                            + bw[5] * k6[i] + bw[6] * k7[i])
                    i_out += 1
                t = t_new
                for i in range(n):
                    y[i] = yn[i]
                    k1[i] = k7[i]
                n_steps += 1
                fac = 5.0 if err == 0.0 else min(5.0, 0.9 * err ** -0.2)
                h_new = h * fac
                if land:
                    h_new = max(h_new, h_prop)  # a short landing step does not shrink h
                h = h_new
            else:
                n_rej += 1
                land = False
                h = h * max(0.2, 0.9 * err ** -0.2)
                if h < 1e-14 * span:
                    return y, y_out, n_steps, n_rej, h, 1
                continue
        if not (math.isfinite(y[0]) and math.isfinite(y[1]) and math.isfinite(y[4])
                and math.isfinite(y[5])):
            return y, y_out, n_steps, n_rej, h, 2
        if math.hypot(y[0] - y[4], y[1] - y[5]) > divergence_m:
            return y, y_out, n_steps, n_rej, h, 2
        if land and method == 1:
            while i_out < out_t.shape[0] and out_t[i_out] <= t + 1e-12 * span:
                y_out[i_out, :] = y
                i_out += 1
    return y, y_out, n_steps, n_rej, h, 0


@njit(cache=True)
def contact_outputs(out_t: np.ndarray, y_out: np.ndarray, p: np.ndarray, kt: np.ndarray,
                    kf: np.ndarray, krev: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per output sample: ``N``, ``T``, ``v_t``, ``Omega`` and the stator acceleration
    (complex) from the same right-hand side the integrator used."""
    m = out_t.shape[0]
    nn = np.empty(m)
    tt = np.empty(m)
    vt = np.empty(m)
    om = np.empty(m)
    acc = np.empty(m, dtype=np.complex128)
    dy = np.empty(y_out.shape[1])
    for k in range(m):
        a, b, c, d = evaluate(out_t[k], y_out[k], p, kt, kf, krev, dy)
        nn[k] = a
        tt[k] = b
        vt[k] = c
        om[k] = d
        acc[k] = dy[6] + 1j * dy[7]
    return nn, tt, vt, om, acc


@njit(cache=True)
def rhs(t: float, y: np.ndarray, p: np.ndarray, kt: np.ndarray, kf: np.ndarray,
        krev: np.ndarray) -> np.ndarray:
    """The state derivative as a new array (for scipy's ``solve_ivp`` references)."""
    dy = np.empty(y.shape[0])
    evaluate(t, y, p, kt, kf, krev, dy)
    return dy
