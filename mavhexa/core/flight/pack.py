"""From a :class:`~mavhexa.core.params.Config` to the core's buffers: constants and a first state.

This is the boundary where strings become enums, the frame table becomes the rotor
coefficients and the allocation block, and derived constants (1/m, tan of the tilt limit) are
computed once. Everything here runs in Python, once per configuration change, never per tick.
"""

from __future__ import annotations

import math

import numpy as np

from mavhexa.core.flight import nav, plant
from mavhexa.core.flight.layout import (
    C_B,
    C_CONTROLLER,
    C_COS_TILT,
    C_DAMP_J,
    C_FAILED,
    C_FF,
    C_FILT_W,
    C_GAINS,
    C_GRAV,
    C_INV_M,
    C_INV_TAU,
    C_J,
    C_JR,
    C_KDM,
    C_KR,
    C_LAW,
    C_M_ROTORS,
    C_MASS,
    C_MIN_UP,
    C_MIXER,
    C_MODEL,
    C_N,
    C_NAV,
    C_NX,
    C_OBS_GAIN,
    C_P_J,
    C_P_KDM,
    C_P_KR,
    C_PID,
    C_RK2,
    C_ROTORS,
    C_SENS,
    C_SENSE,
    C_SHAPERS,
    C_SIZE,
    C_SPIN,
    C_SWITCH,
    C_TAN_TILT,
    C_THRUST_MAX,
    C_W_HI,
    C_W_LO,
    CS_ACC_BIAS,
    CS_ACC_RND,
    CS_ACC_WALK,
    CS_BARO_DRIFT,
    CS_BARO_GLITCH,
    CS_BARO_ON,
    CS_BARO_RND,
    CS_FIELD,
    CS_GPS_GLITCH,
    CS_GPS_LAG,
    CS_GPS_ON,
    CS_GPS_PERIOD,
    CS_GPS_RND,
    CS_GPS_VRND,
    CS_GYRO_BIAS,
    CS_GYRO_RND,
    CS_GYRO_WALK,
    CS_MAG_OFS,
    CS_MAG_ON,
    CS_MAG_RND,
    CS_Q_ACC,
    CS_R_BARO,
    CS_R_GPS_POS,
    CS_R_GPS_VEL,
    F_GROUND,
    GAIN_STRIDE,
    MOTORS_MAX,
    P_ANGLE_RP,
    P_ANGLE_YAW,
    P_POS_XY,
    P_POS_Z,
    P_RATE_RP,
    P_RATE_YAW,
    P_VEL_XY,
    P_VEL_Z,
    P_VMAX_XY,
    P_VMAX_Z,
    R_KT,
    R_PITCH,
    R_ROLL,
    R_YAW,
    S_SIZE,
    S_X,
    Controller,
    Feedforward,
    Integrator,
    Law,
    Model,
    Switching,
)
from mavhexa.core.flight.mixer import pack_mixer
from mavhexa.core.flight.tick import hold_reference_here
from mavhexa.core.model.rotors import allocation_matrix
from mavhexa.core.params import Config

AXES = ("x", "y", "z", "roll", "pitch", "yaw")


def state_size(model: Model, n_rotors: int) -> int:
    """Entries of the plant state: full 13 + n, paper 12 + n."""
    return (12 if model == Model.PAPER else 13) + n_rotors


def rotor_block(c: np.ndarray, k: int, airframe, motors) -> None:
    """A rotor block at c[k]: kT, each rotor's roll and pitch lever (about the centre of
    gravity) times kT, its yaw torque coefficient (R_* offsets)."""
    kt, kq = airframe.kt_n_per_rad2_s2, airframe.kq_nm_per_rad2_s2
    c[k + R_KT] = kt
    for i, m in enumerate(motors):
        x, y = m.position_frd_m(airframe.arm_m)
        x, y = x - airframe.cg_x_m, y - airframe.cg_y_m  # the arm about the centre of gravity
        c[k + R_ROLL + i], c[k + R_PITCH + i] = -y * kt, x * kt
        c[k + R_YAW + i] = m.spin * kq


#: fewer satellites than this: no fix
GPS_MIN_SATS = 4
#: the earth's field where the vehicle flies, NED mGauss (Canberra's magnitude and inclination,
#: no declination)
EARTH_FIELD_NED_MGAUSS = (232.0, 0.0, -529.0)


def sensors_block(c: list[float], s) -> None:
    """The sensors' constants (CS_* from C_SENS) and whether they run: when the controller
    flies on the estimate (a vehicle may turn them on besides, for its telemetry)."""
    c[C_NAV] = 1.0 if s.navigation == "estimate" else 0.0
    c[C_SENSE] = c[C_NAV]
    k = C_SENS
    c[k + CS_GYRO_RND], c[k + CS_ACC_RND] = s.gyro_noise_rad_s, s.accel_noise_m_s2
    c[k + CS_GYRO_BIAS:k + CS_GYRO_BIAS + 3] = s.gyro_bias_frd_rad_s
    c[k + CS_ACC_BIAS:k + CS_ACC_BIAS + 3] = s.accel_bias_frd_m_s2
    c[k + CS_GYRO_WALK], c[k + CS_ACC_WALK] = s.gyro_walk_rad_s, s.accel_walk_m_s2
    c[k + CS_GPS_ON] = float(s.gps_enable and s.gps_numsats >= GPS_MIN_SATS)
    c[k + CS_GPS_PERIOD] = 1.0 / s.gps_rate_hz
    c[k + CS_GPS_LAG], c[k + CS_GPS_RND] = s.gps_lag_s, s.gps_noise_m
    c[k + CS_GPS_VRND:k + CS_GPS_VRND + 3] = s.gps_vel_noise_m_s
    c[k + CS_GPS_GLITCH:k + CS_GPS_GLITCH + 3] = s.gps_glitch_ned_m
    c[k + CS_BARO_ON], c[k + CS_BARO_RND] = float(s.baro_enable), s.baro_noise_m
    c[k + CS_BARO_DRIFT], c[k + CS_BARO_GLITCH] = s.baro_drift_m_s, s.baro_glitch_m
    c[k + CS_MAG_ON], c[k + CS_MAG_RND] = float(s.mag_enable), s.mag_noise_mgauss
    c[k + CS_MAG_OFS:k + CS_MAG_OFS + 3] = s.mag_offset_frd_mgauss
    c[k + CS_FIELD:k + CS_FIELD + 3] = EARTH_FIELD_NED_MGAUSS
    # what the estimator assumes: the variance of uniform noise (a^2 / 3), above a floor
    # SITL's reported accuracy, 0.3 m at its HDOP of 1.21, grows with the HDOP
    c[k + CS_R_GPS_POS] = max(s.gps_noise_m ** 2 / 3.0, (0.3 * s.gps_hdop / 1.21) ** 2)
    c[k + CS_R_GPS_VEL] = max(max(s.gps_vel_noise_m_s) ** 2 / 3.0, 0.1 ** 2)
    c[k + CS_R_BARO] = max(s.baro_noise_m ** 2 / 3.0, 0.05 ** 2)
    c[k + CS_Q_ACC] = max(s.accel_noise_m_s2 ** 2 / 3.0, 0.05 ** 2)


def constants(config: Config, failed=(), reallocate: bool = True,
              truth: Config | None = None) -> np.ndarray:
    """The constants buffer of a vehicle flying ``config``, with rotors ``failed`` (0-based)
    producing nothing; ``reallocate``: the mixer knows about them. ``truth`` (default
    ``config``) is the airframe and rotors the vehicle really has, while the controller, its
    observers and the mixer assume ``config``'s: a model error. Its frame must be the same."""
    a, rotor, smc, g, pid = config.airframe, config.rotor, config.smc, config.guidance, config.pid
    motors = a.motors
    t = config if truth is None else truth
    ta, trotor = t.airframe, t.rotor
    if ta.motors != motors or ta.gravity_m_s2 != a.gravity_m_s2:
        raise ValueError("the truth must have the frame and the gravity of the configuration")
    n = len(motors)
    if n > MOTORS_MAX:
        raise ValueError(f"the core flies at most {MOTORS_MAX} rotors")
    model = Model[config.sim.model.upper()]
    c = [0.0] * C_SIZE
    c[C_MODEL], c[C_RK2] = model, Integrator[config.sim.integrator.upper()] == Integrator.RK2
    c[C_CONTROLLER] = Controller[config.sim.controller.upper()]
    c[C_SWITCH] = Switching[smc.switching.upper()]
    c[C_FF] = Feedforward[smc.feedforward.upper()]
    c[C_N], c[C_NX] = n, state_size(model, n)
    # the controller's model
    c[C_MASS], c[C_GRAV] = a.mass_kg, a.gravity_m_s2
    c[C_KDM] = a.drag_n_s_m / a.mass_kg
    c[C_J:C_J + 3] = a.inertia_kg_m2
    c[C_KR] = a.damping_nm_s_rad
    kt = a.kt_n_per_rad2_s2
    c[C_W_LO], c[C_W_HI] = rotor.omega_min_rad_s, rotor.omega_max_rad_s
    # the plant's own values
    c[C_INV_M], c[C_P_KDM] = 1.0 / ta.mass_kg, ta.drag_n_s_m / ta.mass_kg
    jx, jy, jz = c[C_P_J:C_P_J + 3] = ta.inertia_kg_m2
    c[C_P_KR], c[C_JR] = ta.damping_nm_s_rad, trotor.inertia_kg_m2
    c[C_INV_TAU] = 1.0 / trotor.time_constant_s
    rotor_block(c, C_ROTORS, ta, motors)  # the rotors the plant has
    rotor_block(c, C_M_ROTORS, a, motors)  # the controller's model of them
    for i, m in enumerate(motors):
        c[C_SPIN + i] = float(m.spin)
        c[C_FAILED + i] = float(i in failed)
    c[C_B:C_B + 3] = ((jy - jz) / jx, (jz - jx) / jy, (jx - jy) / jz)
    kr = ta.damping_nm_s_rad
    c[C_DAMP_J:C_DAMP_J + 3] = (-kr / jx, -kr / jy, -kr / jz)
    c[C_MIN_UP] = 0.1 * a.gravity_m_s2
    c[C_TAN_TILT], c[C_COS_TILT] = math.tan(g.tilt_max_rad), math.cos(g.tilt_max_rad)
    c[C_OBS_GAIN:C_OBS_GAIN + 2] = (smc.observer_lin_1_s, smc.observer_ang_1_s)
    for i, name in enumerate(AXES):
        axis = getattr(smc, name)
        c[C_LAW + i] = Law[axis.law.upper()]
        at = C_GAINS + GAIN_STRIDE * i
        c[at:at + GAIN_STRIDE] = (axis.lam, axis.k, axis.phi, axis.k1, axis.k2)
    p = C_PID
    c[p + P_POS_XY], c[p + P_POS_Z] = pid.pos_xy.p, pid.pos_z.p
    for at, stage in ((P_VEL_XY, pid.vel_xy), (P_VEL_Z, pid.vel_z), (P_RATE_RP, pid.rate_rp),
                      (P_RATE_YAW, pid.rate_yaw)):
        c[p + at:p + at + 4] = (stage.p, stage.i, stage.d, stage.imax)
    c[p + P_ANGLE_RP], c[p + P_ANGLE_YAW] = pid.angle_rp.p, pid.angle_yaw.p
    c[p + P_VMAX_XY] = g.speed_xy_max_m_s
    up, down = g.speed_up_max_m_s, g.speed_down_max_m_s
    c[p + P_VMAX_Z] = up if up > down else down
    limits = ((g.pos_gain_1_s, -g.speed_xy_max_m_s, g.speed_xy_max_m_s, g.accel_xy_max_m_s2),) * 2 + (
        (g.pos_gain_1_s, -up, down, g.accel_z_max_m_s2),
        (g.yaw_gain_1_s, -g.yaw_rate_max_rad_s, g.yaw_rate_max_rad_s, g.yaw_accel_max_rad_s2))
    for i, (k, lo, hi, acc) in enumerate(limits):
        c[C_SHAPERS + 5 * i:C_SHAPERS + 5 * i + 5] = (k, lo, hi, acc, acc / (k * k))
    c[C_FILT_W] = g.attitude_filter_rad_s
    c[C_THRUST_MAX] = n * kt * rotor.omega_max_rad_s * rotor.omega_max_rad_s
    # SIM_MOT_WMIN above SIM_MOT_WMAX cannot fly (a pre-arm failure); the mixer then works
    # with the upper limit alone
    w_lo = rotor.omega_min_rad_s if rotor.omega_min_rad_s <= rotor.omega_max_rad_s else 0.0
    sensors_block(c, config.sensors)
    block = pack_mixer(allocation_matrix(a, motors), w_lo, rotor.omega_max_rad_s, tuple(failed),
                       reallocate)
    c[C_MIXER:C_MIXER + len(block)] = block
    return np.array(c, dtype=np.float64)


def initial_state(c, pos_ned_m=(0.0, 0.0, 0.0), yaw_rad: float = 0.0, omega_rad_s: float = 0.0,
                  on_ground: bool = True) -> np.ndarray:
    """A state buffer at rest at ``pos_ned_m`` with heading ``yaw_rad``, every rotor at
    ``omega_rad_s``, disarmed, with the kin block filled and the reference here."""
    st = np.zeros(S_SIZE)
    st[S_X:S_X + 3] = pos_ned_m
    plant.rest_attitude(st, S_X, c, float(yaw_rad))
    x0 = S_X + state_size(Model(int(c[C_MODEL])), 0)
    for i in range(int(c[C_N])):
        st[x0 + i] = float(omega_rad_s)
    st[F_GROUND] = 1.0 if on_ground else 0.0
    plant.kinematics(st, c)
    nav.view_truth(st)
    hold_reference_here(st)
    return st
