"""The compiled tick: :class:`FastVehicle` runs :meth:`Vehicle.step` as one numba kernel.

``mavhexa.vehicle.Vehicle`` (pure Python) stays the reference; this module does the same
arithmetic in the same order, so both give bit-identical results on the same platform
(tests/test_fast.py holds them together). One ``@njit(cache=True)`` function, :func:`tick`,
does a whole 400 Hz tick: reference shaping (the four ``Shaper``), the disturbance truth,
the sliding-mode controller (both switching modes, all three feed-forwards), the observers,
the tilt/thrust link, the attitude command filter, the moment inversion, the mixer's
unsaturated fast path, the plant step (full or paper model, RK4 or RK2, motor lag,
quaternion normalisation, ground contact) and the NaN guard.

What stays Python:

- the environment ``sample()`` (its EnvSample is passed in as nine floats);
- the saturating mixer: when the minimum-norm solution leaves the rotor bounds the kernel
  returns :data:`NEED_MIX` after the controller, the Python :class:`Mixer` solves that
  tick, and a second kernel call (``finish=True``) completes it from the rotor commands;
- the PID controller: a ``FastVehicle`` with ``sim.controller = "pid"`` runs
  :meth:`Vehicle.step` (and :func:`make_vehicle` gives a plain ``Vehicle`` for it).

All per-tick state lives in one float64 array (layout ``S_*`` below) and the parameters in
another (``C_*``, rebuilt by ``set_config`` and ``fail_rotors``). :meth:`FastVehicle.signals`
and ``kin`` build the reference's records from the arrays only when asked.

Numba: imported here unless ``MAVHEXA_JIT=0`` (``HAVE_NUMBA`` tells); without it the kernel
runs as plain Python (slow but correct) and :func:`make_vehicle` returns the reference
``Vehicle``. The kernel is compiled when the first FastVehicle is built (about 6 s) and
cached on disk, then loaded in about 0.2 s: numba's cache is ``__pycache__`` beside this
file, or the user cache directory (``~/.cache/numba``) where that is read-only, or
``NUMBA_CACHE_DIR``. numba keeps Python's error model: a float division by zero raises
ZeroDivisionError, as in the reference.
"""

from __future__ import annotations

import math
import os
import struct
import sys

import numpy as np

from mavhexa.control.base import ControlOutput, DisturbanceTruth
from mavhexa.control import guidance
from mavhexa.control.guidance import Reference
from mavhexa.model import plant
from mavhexa.model.plant import Kinematics
from mavhexa.model.rotors import MixResult
from mavhexa.params import Config
from mavhexa.vehicle import Setpoint, Signals, Vehicle

try:
    if os.environ.get("MAVHEXA_JIT", "1") == "0":
        raise ImportError("MAVHEXA_JIT=0")
    from numba import config as _numba_config
    from numba import njit
    HAVE_NUMBA = not _numba_config.DISABLE_JIT  # NUMBA_DISABLE_JIT=1: the kernel is plain Python
except ImportError:
    HAVE_NUMBA = False

    def njit(*args, **kwargs):  # type: ignore[no-redef]
        """Stand-in for numba.njit: the kernel runs as plain Python."""
        if args and callable(args[0]):
            return args[0]
        return lambda fn: fn

N_ROTORS = 6
NEED_MIX, NAN_REJECT = 1, 2  # tick() return bits
# CPython >= 3.12 sums floats with Neumaier compensation; the kernel's sums follow suit
NEUMAIER_SUM = sys.version_info >= (3, 12)
PI = math.pi
TWO_PI = 2.0 * math.pi
SPLIT = 134217729.0  # 2**27 + 1, Veltkamp splitting constant
DBL_MIN = sys.float_info.min


def _offsets(*fields: tuple[str, int]) -> tuple[int, ...]:
    """Start index of each (name, size) field laid end to end, then the total size."""
    starts, at = [], 0
    for _, size in fields:
        starts.append(at)
        at += size
    return (*starts, at)


# ------------------------------------------------------------------ state array layout
# the control block (ControlOutput's fields in order)
(O_THRUST, O_MOMENT, O_U_THRUST, O_U_ANG, O_ATT_SP, O_ATT_RATE, O_SURF, O_D_ACC, O_D_ANG,
 O_SIZE) = _offsets(
    ("thrust", 1), ("moment", 3), ("u_thrust", 3), ("u_ang", 3), ("attitude_sp", 3),
    ("attitude_sp_rate", 3), ("surfaces", 6), ("dist_acc_est", 3), ("dist_ang_est", 3))
(S_X, S_XN, S_XT, S_K1, S_K2, S_K3, S_K4, S_KIN, S_SHAPER, S_OUT, S_MIX, S_CMD, S_TRUTH,
 S_FILTER, S_OBS, S_SP, S_CLIP, S_ACC, S_FLAGS, S_SIZE) = _offsets(
    ("x", 19),  # plant state (full 19, paper 18)
    ("x_new", 19), ("x_tmp", 19), ("k1", 19), ("k2", 19), ("k3", 19), ("k4", 19),
    # kin to truth: what signals() reports, in one run
    ("kin", 25),  # pos 3, vel 3, quat 4, euler 3, rate_frd 3, euler_rate 3, omega 6
    ("shapers", 12),  # x, y, z, yaw: (value, rate, acc)
    ("control", O_SIZE),
    ("mix", 6),  # the mixer's omega commands, rad/s
    ("cmd", 6),  # the commands after failed rotors are zeroed
    ("truth", 6),  # DisturbanceTruth acc 3, ang 3
    ("filters", 6),  # roll, pitch: (value, rate, acc)
    ("observers", 14),  # lin, ang: (z 3, estimate 3, started)
    ("setpoint", 8),  # pos 3, yaw, vel_ff 3, yaw_rate_ff
    ("clip", 6),  # the commands within the rotor speed limits
    ("acc", 3),  # scratch: the outer then the inner loop's accelerations
    ("flags", 2))  # on_ground, armed (the previous tick had a set point)
K_POS, K_VEL, K_QUAT, K_EUL, K_RATE, K_EUL_RATE, K_OMEGA = (S_KIN + i
                                                           for i in (0, 3, 6, 10, 13, 16, 19))
F_GROUND, F_ARMED = S_FLAGS, S_FLAGS + 1
OBS_LIN, OBS_ANG = S_OBS, S_OBS + 7

# ------------------------------------------------------------------ constants array layout
(C_MODEL, C_RK2, C_SIGN, C_FF, C_TWO, C_MASS, C_GRAV, C_INV_M, C_KDM, C_J, C_KR, C_JR,
 C_INV_TAU, C_KT, C_W_LO, C_W_HI, C_ROLL_K, C_PITCH_K, C_YAW_K, C_SPIN, C_B, C_DAMP_J, C_MIN_UP,
 C_TAN_TILT, C_COS_TILT, C_OBS_GAIN, C_GAINS, C_SHAPERS, C_FILT_W, C_FILT_W2, C_PINV, C_LO,
 C_HI, C_FAILED, C_SIZE) = _offsets(
    ("model paper", 1), ("rk2", 1), ("switching sign", 1), ("feedforward 0/1/2", 1), ("2.0", 1),
    ("mass", 1), ("gravity", 1), ("1/mass", 1), ("drag/mass", 1), ("inertia", 3),
    ("damping", 1), ("rotor inertia", 1), ("1/tau", 1), ("kT", 1), ("omega lo", 1),
    ("omega hi", 1), ("roll k", 6), ("pitch k", 6), ("yaw k", 6), ("spin", 6),
    ("paper b", 3), ("paper -damping/J", 3), ("min up", 1), ("tan tilt", 1), ("cos tilt", 1),
    ("observer gains", 2), ("smc gains", 18),  # x y z roll pitch yaw: (lam, k, phi)
    ("shapers", 20),  # x y z yaw: (k, rate lo, rate hi, accel max, linear)
    ("filter w", 1), ("filter w^2", 1), ("mixer pinv", 24), ("lo", 6), ("hi", 6), ("failed", 6))
FF_NONE, FF_ORACLE, FF_ESTIMATED = 0, 1, 2


# ------------------------------------------------------------------ scalar helpers (CPython semantics)


# the plant's and the guidance's plain-float pieces, compiled as they are (no mirror)
_bound_rates = njit(plant.bound_rates)
_approach_speed = njit(guidance.approach_speed)
_limit_2d = njit(guidance.limit_2d)


@njit
def _py_min(a, b):
    """Python's min(a, b): the first unless the second is smaller."""
    return b if b < a else a


@njit
def _py_max(a, b):
    """Python's max(a, b)."""
    return b if b > a else a


@njit
def _clamp(v, lo, hi):
    """min(max(v, lo), hi), as the reference writes it."""
    return _py_min(_py_max(v, lo), hi)


@njit
def _wrap_pi(angle):
    """frames.wrap_pi (numba's float % follows Python's: the sign of the divisor)."""
    return (angle + PI) % TWO_PI - PI


@njit
def _sum_add(total, comp, x):
    """One term of builtin sum() over floats: (new total, compensation)."""
    t = total + x
    if NEUMAIER_SUM:
        if abs(total) >= abs(x):
            comp += (total - t) + x
        else:
            comp += (x - t) + total
    return t, comp


@njit
def _sum_end(total, comp):
    """Close a builtin sum() (adds CPython >= 3.12's compensation)."""
    if NEUMAIER_SUM and comp != 0.0 and math.isfinite(comp):
        return total + comp
    return total


@njit
def _two_product(x, y):
    """x * y as an unevaluated sum hi + lo (Dekker, exact)."""
    z = x * y
    t = x * SPLIT
    xh = t - (t - x)
    xl = x - xh
    t = y * SPLIT
    yh = t - (t - y)
    yl = y - yh
    return z, ((xh * yh - z) + xh * yl + xl * yh) + xl * yl


@njit
def _norm2_scaled(x, y, mx):
    """CPython's vector_norm for two non-negative finite values with max ``mx`` > 0."""
    scale = math.ldexp(1.0, -math.frexp(mx)[1])
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for v in (x * scale, y * scale):
        hi, lo = _two_product(v, v)
        s = csum + hi
        frac2 += (csum - s) + hi
        csum = s
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _two_product(-h, h)
    s = csum + hi
    frac2 += (csum - s) + hi
    csum = s
    frac1 += lo
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)
    return h / scale


@njit
def _hypot(x, y):
    """math.hypot(x, y) exactly as CPython computes it (the C library's may differ by an ulp)."""
    x, y = abs(x), abs(y)
    if math.isinf(x) or math.isinf(y):
        return math.inf
    if math.isnan(x) or math.isnan(y):
        return math.nan
    mx = y if y > x else x
    if mx == 0.0:
        return mx
    if math.frexp(mx)[1] < -1023:
        return DBL_MIN * _norm2_scaled(x / DBL_MIN, y / DBL_MIN, mx / DBL_MIN)
    return _norm2_scaled(x, y, mx)


@njit
def _rotor_wrench(omega, c):
    """(thrust N, roll, pitch, yaw N m) of the rotor speeds ``omega`` (rad/s), as rotor_wrench."""
    t, tc, r, rc, p, pc, y, yc = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for i in range(N_ROTORS):
        w2 = omega[i] * omega[i]
        t, tc = _sum_add(t, tc, w2)
        r, rc = _sum_add(r, rc, c[C_ROLL_K + i] * w2)
        p, pc = _sum_add(p, pc, c[C_PITCH_K + i] * w2)
        y, yc = _sum_add(y, yc, c[C_YAW_K + i] * w2)
    return c[C_KT] * _sum_end(t, tc), _sum_end(r, rc), _sum_end(p, pc), _sum_end(y, yc)


@njit
def _quat_from_euler(roll, pitch, yaw):
    """frames.quat_from_euler."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


@njit
def _yaw_from_quat(w, x, y, z):
    """The yaw of frames.euler_from_quat."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@njit
def _dcm_from_quat(w, x, y, z):
    """frames.dcm_from_quat, C_b^n row by row as a flat 9-tuple."""
    return (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y))


@njit
def _mat_t_vec(m, v0, v1, v2):
    """frames.mat_t_vec of a flat 3x3 ``m``: m.T @ v."""
    return (m[0] * v0 + m[3] * v1 + m[6] * v2, m[1] * v0 + m[4] * v1 + m[7] * v2,
            m[2] * v0 + m[5] * v1 + m[8] * v2)


@njit
def _body_rates_from_euler(cr, sr, cp, sp, dr, dp, dy):
    """frames.body_rates_from_euler from the cos/sin of roll and pitch."""
    return dr - sp * dy, cr * dp + sr * cp * dy, -sr * dp + cr * cp * dy


# ------------------------------------------------------------------ plant


@njit
def _accel_ned(c, thrust, c13, c23, c33, x, env):
    """_Plant._accel_ned: NED acceleration (m/s^2) of state ``x`` with thrust (N) along -z_b."""
    wn, we, wd, fn, fe, fd = env[0], env[1], env[2], env[3], env[4], env[5]
    inv_m, kdm = c[C_INV_M], c[C_KDM]
    tm = thrust * inv_m
    return (-tm * c13 - kdm * (x[3] - wn) + fn * inv_m,
            -tm * c23 - kdm * (x[4] - we) + fe * inv_m,
            c[C_GRAV] - tm * c33 - kdm * (x[5] - wd) + fd * inv_m)


@njit
def _deriv_full(x, dx, c, clip, env):
    """FullPlant.derivative_fn: dx = d(x)/dt under the held command ``clip``."""
    qw, qx, qy, qz, p, q, r = x[6], x[7], x[8], x[9], x[10], x[11], x[12]
    jx, jy, jz = c[C_J], c[C_J + 1], c[C_J + 2]
    kr, jr, inv_tau = c[C_KR], c[C_JR], c[C_INV_TAU]
    w_r, w_rc, dw_r, dw_rc = 0.0, 0.0, 0.0, 0.0
    for i in range(N_ROTORS):
        w = x[13 + i]
        dw = (clip[i] - w) * inv_tau
        dx[13 + i] = dw
        w_r, w_rc = _sum_add(w_r, w_rc, c[C_SPIN + i] * w)
        dw_r, dw_rc = _sum_add(dw_r, dw_rc, c[C_SPIN + i] * dw)
    w_r, dw_r = _sum_end(w_r, w_rc), _sum_end(dw_r, dw_rc)
    thrust, m_p, m_q, m_r = _rotor_wrench(x[13:], c)
    dcm = _dcm_from_quat(qw, qx, qy, qz)
    mbx, mby, mbz = _mat_t_vec(dcm, env[6], env[7], env[8])
    dx[0], dx[1], dx[2] = x[3], x[4], x[5]
    dx[3], dx[4], dx[5] = _accel_ned(c, thrust, dcm[2], dcm[5], dcm[8], x, env)
    dx[6] = 0.5 * (-qx * p - qy * q - qz * r)
    dx[7] = 0.5 * (qw * p + qy * r - qz * q)
    dx[8] = 0.5 * (qw * q - qx * r + qz * p)
    dx[9] = 0.5 * (qw * r + qx * q - qy * p)
    dx[10] = (m_p + (jy - jz) * q * r - kr * p + jr * w_r * q + mbx) / jx
    dx[11] = (m_q + (jz - jx) * p * r - kr * q - jr * w_r * p + mby) / jy
    dx[12] = (m_r + (jx - jy) * p * q - kr * r + jr * dw_r + mbz) / jz


@njit
def _deriv_paper(x, dx, c, wrench, env):
    """PaperPlant.derivative_fn: dx = d(x)/dt; ``wrench`` is the held command's rotor wrench."""
    thrust, m_p, m_q, m_r = wrench
    roll, pitch, yaw, dr, dp, dy = x[6], x[7], x[8], x[9], x[10], x[11]
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    dx[0], dx[1], dx[2] = x[3], x[4], x[5]
    dx[3], dx[4], dx[5] = _accel_ned(c, thrust, cr * sp * cy + sr * sy, cr * sp * sy - sr * cy,
                                     cr * cp, x, env)
    dx[6], dx[7], dx[8] = dr, dp, dy
    dx[9] = (m_p + env[6]) / c[C_J] + c[C_B] * dp * dy + c[C_DAMP_J] * dr
    dx[10] = (m_q + env[7]) / c[C_J + 1] + c[C_B + 1] * dr * dy + c[C_DAMP_J + 1] * dp
    dx[11] = (m_r + env[8]) / c[C_J + 2] + c[C_B + 2] * dr * dp + c[C_DAMP_J + 2] * dy
    for i in range(N_ROTORS):
        dx[12 + i] = 0.0


@njit
def _deriv(x, dx, c, paper, clip, wrench, env):
    """The configured model's derivative."""
    if paper:
        _deriv_paper(x, dx, c, wrench, env)
    else:
        _deriv_full(x, dx, c, clip, env)


@njit
def _axpy(out, x, h, k, n):
    """out = x + h k over the first n entries (a Runge-Kutta stage point)."""
    for i in range(n):
        out[i] = x[i] + h * k[i]


@njit
def _integrate(st, c, dt, paper, n, env):
    """integrate.rk4_step / rk2_step of the plant state into the x_new block."""
    x, xn, xt = st[S_X:S_X + 19], st[S_XN:S_XN + 19], st[S_XT:S_XT + 19]
    k1, k2, k3, k4 = st[S_K1:S_K1 + 19], st[S_K2:S_K2 + 19], st[S_K3:S_K3 + 19], st[S_K4:S_K4 + 19]
    clip = st[S_CLIP:S_CLIP + N_ROTORS]
    wrench = _rotor_wrench(clip, c)  # the paper model's (held) rotor wrench
    _deriv(x, k1, c, paper, clip, wrench, env)
    if c[C_RK2] != 0.0:
        _axpy(xt, x, dt, k1, n)
        _deriv(xt, k2, c, paper, clip, wrench, env)
        h2 = 0.5 * dt
        for i in range(n):
            xn[i] = x[i] + h2 * (k1[i] + k2[i])
        return
    h2 = 0.5 * dt
    _axpy(xt, x, h2, k1, n)
    _deriv(xt, k2, c, paper, clip, wrench, env)
    _axpy(xt, x, h2, k2, n)
    _deriv(xt, k3, c, paper, clip, wrench, env)
    _axpy(xt, x, dt, k3, n)
    _deriv(xt, k4, c, paper, clip, wrench, env)
    h6 = dt / 6.0
    for i in range(n):
        xn[i] = x[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


@njit
def _plant_step(st, c, dt, env):
    """_Plant.step of the cmd block held for dt, with the vehicle's NaN guard.

    Returns NAN_REJECT (the state is kept) or 0.
    """
    paper = c[C_MODEL] != 0.0
    n = 18 if paper else 19
    lo, hi = c[C_W_LO], c[C_W_HI]
    for i in range(N_ROTORS):
        w = st[S_CMD + i]
        st[S_CLIP + i] = 0.0 if w <= 0.0 else lo if w < lo else hi if w > hi else w
    _integrate(st, c, dt, paper, n, env)
    x = st[S_XN:S_XN + 19]
    if paper:
        for i in range(N_ROTORS):
            x[12 + i] = st[S_CLIP + i]
    else:
        two = c[C_TWO]  # opaque 2.0: x ** 2 as CPython computes it (libm pow)
        norm = math.sqrt(x[6] ** two + x[7] ** two + x[8] ** two + x[9] ** two)
        for i in range(6, 10):
            x[i] = x[i] / norm
    _bound_rates(x, 9 if paper else 10)
    ground = not x[2] < 0.0
    if ground:  # the legs carry it: level, still, on z = 0
        yaw = x[8] if paper else _yaw_from_quat(x[6], x[7], x[8], x[9])
        x[2], x[3], x[4], x[5] = 0.0, 0.0, 0.0, 0.0
        if paper:
            x[6], x[7], x[8], x[9], x[10], x[11] = 0.0, 0.0, yaw, 0.0, 0.0, 0.0
        else:
            x[6], x[7], x[8], x[9] = _quat_from_euler(0.0, 0.0, yaw)
            x[10], x[11], x[12] = 0.0, 0.0, 0.0
    for i in range(n):
        if not math.isfinite(x[i]):
            return NAN_REJECT
    for i in range(n):
        st[S_X + i] = x[i]
    st[F_GROUND] = 1.0 if ground else 0.0
    return 0


@njit
def _kinematics(st, c):
    """plant.kinematics(x) into the kin block."""
    x = st[S_X:S_X + 19]
    for i in range(6):
        st[K_POS + i] = x[i]
    if c[C_MODEL] != 0.0:
        roll, pitch, yaw, dr, dp, dy = x[6], x[7], x[8], x[9], x[10], x[11]
        st[K_QUAT], st[K_QUAT + 1], st[K_QUAT + 2], st[K_QUAT + 3] = _quat_from_euler(roll, pitch, yaw)
        st[K_EUL], st[K_EUL + 1], st[K_EUL + 2] = roll, pitch, yaw
        st[K_RATE], st[K_RATE + 1], st[K_RATE + 2] = _body_rates_from_euler(
            math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), dr, dp, dy)
        st[K_EUL_RATE], st[K_EUL_RATE + 1], st[K_EUL_RATE + 2] = dr, dp, dy
        omega = 12
    else:
        w, qx, qy, qz, p, q, r = x[6], x[7], x[8], x[9], x[10], x[11], x[12]
        roll = math.atan2(2.0 * (w * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
        sp = 2.0 * (w * qy - qz * qx)
        pitch = math.asin(-1.0 if sp < -1.0 else 1.0 if sp > 1.0 else sp)
        st[K_QUAT], st[K_QUAT + 1], st[K_QUAT + 2], st[K_QUAT + 3] = w, qx, qy, qz
        st[K_EUL], st[K_EUL + 1], st[K_EUL + 2] = roll, pitch, _yaw_from_quat(w, qx, qy, qz)
        st[K_RATE], st[K_RATE + 1], st[K_RATE + 2] = p, q, r
        cr, sr = math.cos(roll), math.sin(roll)
        cp, tp = math.cos(pitch), math.tan(pitch)
        st[K_EUL_RATE] = p + (sr * q + cr * r) * tp
        st[K_EUL_RATE + 1] = cr * q - sr * r
        st[K_EUL_RATE + 2] = (sr * q + cr * r) / cp
        omega = 13
    for i in range(N_ROTORS):
        st[K_OMEGA + i] = x[omega + i]


# ------------------------------------------------------------------ guidance and control


@njit
def _shaper_update(sh, k5, target, dt, rate_ff, angular):
    """Shaper.update of ``sh`` = (value, rate, acc) with k5 = (k, rate lo, hi, accel max, linear)."""
    k, rate_lo, rate_hi, accel_max, linear = k5[0], k5[1], k5[2], k5[3], k5[4]
    value, rate = sh[0], sh[1]
    err = target - value
    if angular:
        err = _wrap_pi(err)
    rate_d = math.copysign(_approach_speed(abs(err), k, accel_max, linear), err)
    rate_d = _clamp(rate_d + rate_ff, rate_lo, rate_hi)
    step = accel_max * dt
    acc = _clamp(rate_d - rate, -step, step) / dt
    value += (rate + 0.5 * acc * dt) * dt
    if angular:
        value = _wrap_pi(value)
    sh[0], sh[1], sh[2] = value, rate + acc * dt, acc


@njit
def _shaper_xy(sh, k5, tn, te, dt, ff_n, ff_e):
    """guidance.shape_xy of ``sh`` = (north value, rate, acc, east value, rate, acc), k5 the
    north shaper's (k, rate lo, hi, accel max, linear)."""
    k, speed_max, accel_max, linear = k5[0], k5[2], k5[3], k5[4]
    en, ee = tn - sh[0], te - sh[3]
    dist = math.sqrt(en * en + ee * ee)
    speed = _approach_speed(dist, k, accel_max, linear)
    rn, re = 0.0, 0.0
    if dist > 0.0:
        rn, re = speed * (en / dist), speed * (ee / dist)
    rn, re = _limit_2d(rn + ff_n, re + ff_e, speed_max)
    dn, de = _limit_2d(rn - sh[1], re - sh[4], accel_max * dt)
    for j, d in ((0, dn), (3, de)):
        acc = d / dt
        sh[j] += (sh[j + 1] + 0.5 * acc * dt) * dt
        sh[j + 1] += acc * dt
        sh[j + 2] = acc


@njit
def _filter_update(f, w, w2, target, dt):
    """AttitudeFilter.update of ``f`` = (value, rate, acc), natural frequency w (w2 = w ** 2)."""
    e = math.exp(-w * dt)
    a, b, cc, d = e * (1 + w * dt), e * dt, -e * w * w * dt, e * (1 - w * dt)
    err = f[0] - target
    value = target + a * err + b * f[1]
    rate = cc * err + d * f[1]
    f[0], f[1], f[2] = value, rate, w2 * (target - value) - 2.0 * w * rate


@njit
def _hold_reference_here(st):
    """Vehicle._hold_reference_here: shapers and filters at the current state, observers reset."""
    for i in range(4):  # x, y, z, yaw shapers
        st[S_SHAPER + 3 * i] = st[K_POS + i] if i < 3 else st[K_EUL + 2]
        st[S_SHAPER + 3 * i + 1], st[S_SHAPER + 3 * i + 2] = 0.0, 0.0
    for i in range(2):  # roll, pitch filters
        f = S_FILTER + 3 * i
        st[f], st[f + 1], st[f + 2] = st[K_EUL + i], 0.0, 0.0
    for i in range(14):
        st[S_OBS + i] = 0.0


@njit
def _observer_update(obs, gain, m0, m1, m2, f0, f1, f2, dt):
    """DisturbanceObserver.update of ``obs`` = (z 3, estimate 3, started)."""
    if obs[6] == 0.0:
        obs[0], obs[1], obs[2], obs[6] = -gain * m0, -gain * m1, -gain * m2, 1.0
    h = dt * gain
    obs[0] -= h * (f0 + obs[3])
    obs[1] -= h * (f1 + obs[4])
    obs[2] -= h * (f2 + obs[5])
    obs[3], obs[4], obs[5] = obs[0] + gain * m0, obs[1] + gain * m1, obs[2] + gain * m2


@njit
def _drift(c, p, q, r):
    """Controller._drift: J^-1 (w x J w + k_r w), rad/s^2."""
    jx, jy, jz, kr = c[C_J], c[C_J + 1], c[C_J + 2], c[C_KR]
    return (((jz - jy) * q * r + kr * p) / jx, ((jx - jz) * p * r + kr * q) / jy,
            ((jy - jx) * p * q + kr * r) / jz)


@njit
def _observe(st, c, dt, ri):
    """Controller.observe on the measured rotor wrench; ``ri``: where the rates are in st."""
    if st[F_GROUND] != 0.0:  # landed: contact forces act, forget the estimates
        for i in range(14):
            st[S_OBS + i] = 0.0
        return
    thrust, m_p, m_q, m_r = _rotor_wrench(st[K_OMEGA:K_OMEGA + N_ROTORS], c)
    qw, qx, qy, qz = st[K_QUAT], st[K_QUAT + 1], st[K_QUAT + 2], st[K_QUAT + 3]
    tm = thrust / c[C_MASS]
    v0, v1, v2 = st[K_VEL], st[K_VEL + 1], st[K_VEL + 2]
    k = c[C_KDM]
    _observer_update(st[OBS_LIN:OBS_LIN + 7], c[C_OBS_GAIN], v0, v1, v2,
                     -tm * 2 * (qx * qz + qw * qy) - k * v0,
                     -tm * 2 * (qy * qz - qw * qx) - k * v1,
                     c[C_GRAV] - tm * (1 - 2 * (qx * qx + qy * qy)) - k * v2, dt)
    p, q, r = st[ri], st[ri + 1], st[ri + 2]
    d0, d1, d2 = _drift(c, p, q, r)
    _observer_update(st[OBS_ANG:OBS_ANG + 7], c[C_OBS_GAIN + 1], p, q, r, m_p / c[C_J] - d0,
                     m_q / c[C_J + 1] - d1, m_r / c[C_J + 2] - d2, dt)


@njit
def _smc_law(gains, sign, e, de, acc_ref):
    """One sliding-mode law, gains = (lam, k, phi): (S, acc_ref + lam de + k sw(S))."""
    lam = gains[0]
    s = de + lam * e
    if sign:
        sw = 0.0 if s == 0.0 else math.copysign(1.0, s)
    else:
        v = s / gains[2]
        sw = -1.0 if v < -1.0 else 1.0 if v > 1.0 else v
    return s, acc_ref + lam * de + gains[1] * sw


@njit
def _truth(st, c, env):
    """Vehicle._disturbance_truth into the truth block."""
    mass, k = c[C_MASS], c[C_KDM]
    for i in range(3):
        st[S_TRUTH + i] = env[3 + i] / mass + k * env[i]
    mn, me, md = env[6], env[7], env[8]
    if c[C_MODEL] == 0.0:  # C_n^b M_d
        dcm = _dcm_from_quat(st[K_QUAT], st[K_QUAT + 1], st[K_QUAT + 2], st[K_QUAT + 3])
        mn, me, md = _mat_t_vec(dcm, mn, me, md)
    st[S_TRUTH + 3], st[S_TRUTH + 4], st[S_TRUTH + 5] = mn / c[C_J], me / c[C_J + 1], md / c[C_J + 2]


@njit
def _smc(st, c, dt):
    """SlidingModeController.update, with Controller.tilt, attitude_errors, moment and output."""
    paper, sign = c[C_MODEL] != 0.0, c[C_SIGN] != 0.0
    ri = K_EUL_RATE if paper else K_RATE  # Controller.rates
    _observe(st, c, dt, ri)
    ff = c[C_FF]
    if ff == FF_ESTIMATED:
        d_acc, d_ang = OBS_LIN + 3, OBS_ANG + 3
    elif ff == FF_ORACLE:
        d_acc, d_ang = S_TRUTH, S_TRUTH + 3
    else:
        d_acc, d_ang = -1, -1
    o = S_OUT
    # outer level (x, y, z): the thrust acceleration, NED, into the acc block
    for i in range(3):
        sh = S_SHAPER + 3 * i
        s, a = _smc_law(c[C_GAINS + 3 * i:C_GAINS + 3 * i + 3], sign, st[sh] - st[K_POS + i],
                        st[sh + 1] - st[K_VEL + i], st[sh + 2])
        st[o + O_SURF + i] = s
        st[S_ACC + i] = a + c[C_KDM] * st[K_VEL + i] - (st[d_acc + i] if d_acc >= 0 else 0.0)
    # guidance.thrust_and_tilt at the current attitude, then the attitude command filters
    roll, pitch, yaw = st[K_EUL], st[K_EUL + 1], st[K_EUL + 2]
    ax, ay = st[S_ACC], st[S_ACC + 1]
    az = _py_min(st[S_ACC + 2] - c[C_GRAV], -c[C_MIN_UP])
    horiz = _hypot(ax, ay)
    horiz_max = -az * c[C_TAN_TILT]
    if horiz > horiz_max:
        ax, ay = ax * horiz_max / horiz, ay * horiz_max / horiz
    cy, sy = math.cos(yaw), math.sin(yaw)
    a_fwd, a_right = cy * ax + sy * ay, -sy * ax + cy * ay
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    thrust = c[C_MASS] * -az / _py_max(cr * cp, c[C_COS_TILT])
    w, w2 = c[C_FILT_W], c[C_FILT_W2]
    _filter_update(st[S_FILTER:S_FILTER + 3], w, w2, math.atan2(a_right, _hypot(a_fwd, az)), dt)
    _filter_update(st[S_FILTER + 3:S_FILTER + 6], w, w2, math.atan2(-a_fwd, -az), dt)
    # inner level (roll, pitch, yaw): Euler-angle accelerations into the acc block
    for i in range(3):
        sp_i = S_FILTER + 3 * i if i < 2 else S_SHAPER + 9  # filtered roll/pitch, yaw reference
        e = st[sp_i] - st[K_EUL + i]
        if i == 2:
            e = _wrap_pi(e)
        st[o + O_ATT_SP + i], st[o + O_ATT_RATE + i] = st[sp_i], st[sp_i + 1]
        s, st[S_ACC + i] = _smc_law(c[C_GAINS + 9 + 3 * i:C_GAINS + 12 + 3 * i], sign, e,
                                    st[sp_i + 1] - st[K_EUL_RATE + i], st[sp_i + 2])
        st[o + O_SURF + 3 + i] = s
    # Controller.moment: invert the rigid-body model
    e0, e1, e2 = st[S_ACC], st[S_ACC + 1], st[S_ACC + 2]
    p, q, r = st[ri], st[ri + 1], st[ri + 2]
    if paper:
        dw0, dw1, dw2 = e0, e1, e2
    else:
        dr, dp = st[K_EUL_RATE], st[K_EUL_RATE + 1]
        tp = math.tan(pitch)
        a_, b_ = sr * q + cr * r, cr * q - sr * r
        dw0, dw1, dw2 = _body_rates_from_euler(
            cr, sr, cp, sp, e0 - (dr * b_ * tp + a_ * dp / cp ** c[C_TWO]), e1 - -dr * a_,
            e2 - (dr * b_ / cp + a_ * dp * tp / cp))
    drift = _drift(c, p, q, r)
    for i, dw in enumerate((dw0, dw1, dw2)):
        st[o + O_MOMENT + i] = c[C_J + i] * (dw - (st[d_ang + i] if d_ang >= 0 else 0.0) + drift[i])
        st[o + O_U_ANG + i] = st[o + O_MOMENT + i] / c[C_J + i]
    # Controller.output
    tm = thrust / c[C_MASS]
    st[o + O_THRUST] = thrust
    st[o + O_U_THRUST] = -tm * (cr * sp * cy + sr * sy)
    st[o + O_U_THRUST + 1] = -tm * (cr * sp * sy - sr * cy)
    st[o + O_U_THRUST + 2] = -tm * cr * cp
    for i in range(3):
        st[o + O_D_ACC + i], st[o + O_D_ANG + i] = st[OBS_LIN + 3 + i], st[OBS_ANG + 3 + i]


@njit
def _mix_fast(st, c):
    """Mixer.mix's minimum-norm fast path into the mix block; False if a rotor leaves its bounds."""
    o = S_OUT
    thrust, roll, pitch, yaw = st[o], st[o + 1], st[o + 2], st[o + 3]
    for i in range(N_ROTORS):
        r = C_PINV + 4 * i
        u = c[r] * thrust + c[r + 1] * roll + c[r + 2] * pitch + c[r + 3] * yaw
        if not c[C_LO + i] <= u <= c[C_HI + i]:
            return False
        st[S_MIX + i] = u
    for i in range(N_ROTORS):
        st[S_MIX + i] = math.sqrt(st[S_MIX + i])
    return True


@njit(cache=True)
def tick(st, c, dt, armed, finish, wn, we, wd, fn, fe, fd, mn, me, md):
    """One Vehicle.step of dt (s) on the state array ``st`` with constants ``c``.

    ``armed``: a set point is given (in st's set-point block). The environment sample is
    wind (m/s), force (N) and moment (N m), NED. Returns NEED_MIX when the mixer must
    saturate: the controller has run, and the caller puts the Python mixer's omega commands
    in the mix block and calls again with ``finish`` set. NAN_REJECT: the new state was not
    finite and was dropped.
    """
    env = (wn, we, wd, fn, fe, fd, mn, me, md)
    if not finish:
        _truth(st, c, env)
        if armed != (st[F_ARMED] != 0.0):  # armed or disarmed: start from where it is
            _hold_reference_here(st)
        st[F_ARMED] = 1.0 if armed else 0.0
        if armed:
            # Vehicle._shape: north and east together, then z and yaw
            _shaper_xy(st[S_SHAPER:S_SHAPER + 6], c[C_SHAPERS:C_SHAPERS + 5], st[S_SP], st[S_SP + 1],
                       dt, st[S_SP + 4], st[S_SP + 5])
            for i in range(2, 4):
                _shaper_update(st[S_SHAPER + 3 * i:S_SHAPER + 3 * i + 3],
                               c[C_SHAPERS + 5 * i:C_SHAPERS + 5 * i + 5], st[S_SP + i], dt,
                               st[S_SP + 4 + i], i == 3)
            _smc(st, c, dt)
            if not _mix_fast(st, c):
                return NEED_MIX
        else:
            for i in range(N_ROTORS):
                st[S_MIX + i] = 0.0
    for i in range(N_ROTORS):
        st[S_CMD + i] = 0.0 if c[C_FAILED + i] != 0.0 else st[S_MIX + i]
    result = _plant_step(st, c, dt, env)
    _kinematics(st, c)
    return result


# ------------------------------------------------------------------ the vehicle

_kernel_loaded = False


def _load_kernel(st: np.ndarray, c: np.ndarray) -> None:
    """Compile :func:`tick`, or load it from numba's cache, with a scratch tick on copies of
    a vehicle's arrays: at construction rather than in the first step.

    When numba's CPU target starts it probes scipy's BLAS, importing scipy.linalg (0.1-0.3 s,
    most of a warm start); the kernel needs no linear algebra, so scipy.linalg is hidden for
    that moment unless something has imported it already (numba then uses its own inner
    product for np.convolve/np.correlate; its linear algebra still finds scipy later).
    """
    global _kernel_loaded
    if _kernel_loaded or not HAVE_NUMBA:
        return
    hide = "scipy.linalg" not in sys.modules
    if hide:
        sys.modules["scipy.linalg"] = None  # type: ignore[assignment]  # import -> ImportError
    try:
        tick(st.copy(), c.copy(), 1e-3, False, True, *(0.0,) * 9)
    finally:
        if hide and sys.modules.get("scipy.linalg", 0) is None:
            del sys.modules["scipy.linalg"]
    _kernel_loaded = True


def _kin_record(k: tuple[float, ...]) -> Kinematics:
    """Kinematics of a tuple that starts with the kin block."""
    return Kinematics(k[0:3], k[3:6], k[6:10], k[10:13], k[13:16], k[16:19], k[19:19 + N_ROTORS])


# the signals run of the state array, unpacked to Python floats in one go
_SIGNALS = struct.Struct(f"{S_TRUTH + 6 - S_KIN}d")
_KIN = struct.Struct("25d")


class FastVehicle(Vehicle):
    """A :class:`Vehicle` whose SMC tick runs in the compiled :func:`tick` kernel.

    Same constructor, commands and outputs as the reference. Differences: ``x`` is a float64
    view of the kernel's state (in-place edits reach it, as on the reference's list); the
    Python controller and shapers are not advanced (read :meth:`signals`, as all of mavhexa
    does). With ``sim.controller = "pid"`` every step is the reference :meth:`Vehicle.step`.
    """

    def __init__(self, config: Config, pos_ned_m=(0.0, 0.0, 0.0), yaw_rad: float = 0.0,
                 hovering: bool = False) -> None:
        self._st = np.zeros(S_SIZE)
        self._c = np.zeros(C_SIZE)
        self._reference_path = config.sim.controller != "smc"
        self._kin_obj: Kinematics | None = None
        self._n_x = 0
        super().__init__(config, pos_ned_m, yaw_rad, hovering)
        if len(self.mixer.motors) != N_ROTORS:
            raise ValueError(f"the kernel flies {N_ROTORS} rotors")
        self._mix_py: MixResult | None = None
        self._sp_loaded: Setpoint | None = None
        self._pos_vel = self._st[K_POS:K_POS + 6]  # for the environment sample
        self._pack_state()
        self._pack_constants()
        if not self._reference_path:
            _load_kernel(self._st, self._c)

    # ------------------------------------------------------------------ attributes

    @property
    def x(self):
        """The plant state: a float64 view of the kernel's (a list on the PID path)."""
        return self._x_list if self._reference_path else self._st[S_X:S_X + self._n_x]

    @x.setter
    def x(self, value) -> None:
        if self._reference_path:
            self._x_list = value
        else:
            self._n_x = len(value)
            self._st[S_X:S_X + self._n_x] = value

    @property
    def kin(self) -> Kinematics:
        """The plant state in named form, after the latest step."""
        if self._kin_obj is None:
            self._kin_obj = _kin_record(_KIN.unpack_from(self._st, 8 * S_KIN))
        return self._kin_obj

    @kin.setter
    def kin(self, kin: Kinematics) -> None:
        self._kin_obj = kin
        if not self._reference_path:
            self._st[S_KIN:S_KIN + 25] = (*kin.pos_ned_m, *kin.vel_ned_m_s, *kin.quat, *kin.euler_rad,
                                          *kin.rate_frd_rad_s, *kin.euler_rate_rad_s, *kin.omega_rad_s)

    @property
    def on_ground(self) -> bool:
        """Resting on the ground (z = 0) after the latest step."""
        return self._on_ground if self._reference_path else bool(self._st[F_GROUND] != 0.0)

    @on_ground.setter
    def on_ground(self, value: bool) -> None:
        self._on_ground = bool(value)
        self._st[F_GROUND] = float(value)

    # ------------------------------------------------------------------ commands

    def set_config(self, config: Config) -> None:
        super().set_config(config)
        self._pack_constants()

    def fail_rotors(self, motor_indices, reallocate: bool = True) -> None:
        super().fail_rotors(motor_indices, reallocate)
        self._pack_constants()

    # ------------------------------------------------------------------ stepping

    def step(self, dt_s: float, setpoint: Setpoint | None, env) -> None:
        """Advance by ``dt_s`` (s); see :meth:`Vehicle.step`."""
        if self._reference_path:
            Vehicle.step(self, dt_s, setpoint, env)
            return
        st = self._st
        pv = self._pos_vel.tolist()
        sample = env.sample(self.time_s, dt_s, pv[:3], pv[3:])
        if setpoint is not None and setpoint is not self._sp_loaded:
            st[S_SP:S_SP + 8] = (*setpoint.pos_ned_m, setpoint.yaw_rad, *setpoint.vel_ff_ned_m_s,
                                 setpoint.yaw_rate_ff_rad_s)
            self._sp_loaded = setpoint
        dt = float(dt_s)
        args = (*sample.wind_ned_m_s, *sample.force_ned_n, *sample.moment_ned_nm)
        result = tick(st, self._c, dt, setpoint is not None, False, *args)
        self._mix_py = None
        if result & NEED_MIX:
            o = S_OUT + O_THRUST
            self._mix_py = mix = self.mixer.mix(*st[o:o + 4].tolist())
            st[S_MIX:S_MIX + N_ROTORS] = mix.omega_cmd_rad_s
            result = tick(st, self._c, dt, True, True, *args)
        if result & NAN_REJECT:
            self.nan_rejects += 1
        self._env, self._setpoint = sample, setpoint
        self.time_s += dt_s
        self._kin_obj = None

    def signals(self) -> Signals:
        """What happened in the latest step, as the reference reports it."""
        if self._reference_path:
            return super().signals()
        s = _SIGNALS.unpack_from(self._st, 8 * S_KIN)  # s[i - S_KIN] is st[i]

        def part(start: int, n: int, step: int = 1) -> tuple[float, ...]:
            return s[start - S_KIN:start - S_KIN + n * step:step]

        armed = self._setpoint is not None
        control = mix = None
        if armed:
            o = S_OUT
            control = ControlOutput(s[o + O_THRUST - S_KIN], part(o + O_MOMENT, 3),
                                    part(o + O_U_THRUST, 3), part(o + O_U_ANG, 3),
                                    part(o + O_ATT_SP, 3), part(o + O_ATT_RATE, 3),
                                    part(o + O_SURF, 6), part(o + O_D_ACC, 3), part(o + O_D_ANG, 3))
            mix = self._mix_py or MixResult(part(S_MIX, N_ROTORS), part(o, 4), 1.0, 1.0, 1.0)
        sh = S_SHAPER - S_KIN
        ref = Reference(part(S_SHAPER, 3, 3), part(S_SHAPER + 1, 3, 3), part(S_SHAPER + 2, 3, 3),
                        s[sh + 9], s[sh + 10], s[sh + 11])
        if self._kin_obj is None:
            self._kin_obj = _kin_record(s)  # the run starts with the kin block
        truth = DisturbanceTruth(part(S_TRUTH, 3), part(S_TRUTH + 3, 3))
        return Signals(self.time_s, self._kin_obj, self.on_ground, armed, self._setpoint, ref,
                       control, mix, part(S_CMD, N_ROTORS), self._env, truth, self.failed,
                       self.nan_rejects)

    # ------------------------------------------------------------------ packing

    def _pack_state(self) -> None:
        """Shapers, attitude filters and observers of the Python objects into the state array."""
        st, ctl = self._st, self.controller
        for i, shaper in enumerate((*self._shapers, self._yaw_shaper)):
            st[S_SHAPER + 3 * i:S_SHAPER + 3 * i + 3] = (shaper.value, shaper.rate, shaper.acc)
        for i, filt in enumerate((ctl.roll_filter, ctl.pitch_filter)):
            st[S_FILTER + 3 * i:S_FILTER + 3 * i + 3] = (filt.value, filt.rate, filt.acc)
        for o, obs in ((OBS_LIN, ctl.obs_lin), (OBS_ANG, ctl.obs_ang)):
            started = obs._z is not None
            st[o:o + 7] = (*(obs._z if started else (0.0,) * 3), *obs.estimate, float(started))
        st[F_ARMED] = float(self._setpoint is not None)

    def _pack_constants(self) -> None:
        """Parameters of the config, plant, controller and mixer into the constants array."""
        if self._reference_path:
            return
        cfg, c, plant, ctl, mixer = self.config, self._c, self.plant, self.controller, self.mixer
        a, rotor, smc, g = cfg.airframe, cfg.rotor, cfg.smc, cfg.guidance
        c[C_MODEL] = plant.model == "paper"
        c[C_RK2] = cfg.sim.integrator == "rk2"
        c[C_SIGN] = smc.switching == "sign"
        c[C_FF] = {"none": FF_NONE, "oracle": FF_ORACLE, "estimated": FF_ESTIMATED}[smc.feedforward]
        c[C_TWO] = 2.0
        c[C_MASS], c[C_GRAV] = ctl.mass, ctl.gravity
        c[C_INV_M], c[C_KDM] = 1.0 / a.mass_kg, a.drag_n_s_m / a.mass_kg
        jx, jy, jz = c[C_J:C_J + 3] = a.inertia_kg_m2
        c[C_KR], c[C_JR] = a.damping_nm_s_rad, rotor.inertia_kg_m2
        c[C_INV_TAU] = 1.0 / rotor.time_constant_s
        c[C_KT], c[C_W_LO], c[C_W_HI] = plant._kt, plant._w_lo, plant._w_hi
        for at, values in ((C_ROLL_K, plant._roll_k), (C_PITCH_K, plant._pitch_k),
                           (C_YAW_K, plant._yaw_k), (C_SPIN, plant._spin)):
            c[at:at + N_ROTORS] = values
        c[C_B:C_B + 3] = ((jy - jz) / jx, (jz - jx) / jy, (jx - jy) / jz)
        kr = a.damping_nm_s_rad
        c[C_DAMP_J:C_DAMP_J + 3] = (-kr / jx, -kr / jy, -kr / jz)
        c[C_MIN_UP] = 0.1 * ctl.gravity
        c[C_TAN_TILT], c[C_COS_TILT] = math.tan(g.tilt_max_rad), math.cos(g.tilt_max_rad)
        c[C_OBS_GAIN:C_OBS_GAIN + 2] = (ctl.obs_lin.gain, ctl.obs_ang.gain)
        for i, axis in enumerate((smc.x, smc.y, smc.z, smc.roll, smc.pitch, smc.yaw)):
            c[C_GAINS + 3 * i:C_GAINS + 3 * i + 3] = (axis.lam, axis.k, axis.phi)
        limits = ((-g.speed_xy_max_m_s, g.speed_xy_max_m_s, g.accel_xy_max_m_s2),) * 2 + (
            (-g.speed_up_max_m_s, g.speed_down_max_m_s, g.accel_z_max_m_s2),
            (-g.yaw_rate_max_rad_s, g.yaw_rate_max_rad_s, g.yaw_accel_max_rad_s2))
        for i, (shaper, (lo, hi, acc)) in enumerate(zip((*self._shapers, self._yaw_shaper), limits)):
            c[C_SHAPERS + 5 * i:C_SHAPERS + 5 * i + 5] = (shaper.k, lo, hi, acc, acc / shaper.k ** 2)
        w = ctl.roll_filter.omega
        c[C_FILT_W], c[C_FILT_W2] = w, w ** 2
        c[C_PINV:C_PINV + 4 * N_ROTORS] = [v for row in mixer._fast for v in row]
        c[C_LO:C_LO + N_ROTORS] = [lo for lo, _ in mixer._bounds]
        c[C_HI:C_HI + N_ROTORS] = [hi for _, hi in mixer._bounds]
        c[C_FAILED:C_FAILED + N_ROTORS] = [float(i in self.failed) for i in range(N_ROTORS)]


def make_vehicle(config: Config, **kwargs) -> Vehicle:
    """A FastVehicle when numba is available (and MAVHEXA_JIT != "0") and the controller is
    the SMC, else the reference Vehicle; ``kwargs`` are Vehicle's (pos_ned_m, yaw_rad, hovering)."""
    if HAVE_NUMBA and config.sim.controller == "smc":
        return FastVehicle(config, **kwargs)
    return Vehicle(config, **kwargs)
