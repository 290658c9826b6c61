"""The core's enums and the layouts of its two flat buffers.

A vehicle is two float64 buffers: its state ``st`` (``S_*`` offsets: plant state, scratch, and
everything :meth:`mavhexa.core.vehicle.Vehicle.signals` reports) and its constants ``c`` (``C_*``:
the configuration, packed by :mod:`mavhexa.core.flight.pack`). Its environment is two more
(:mod:`mavhexa.core.flight.environment`). A batch stacks them as rows. Choices are the integer enums
below, stored as floats.
"""

from __future__ import annotations

from enum import IntEnum

from mavhexa.core.flight.mixer import M_SIZE, MIX_OUT, MIX_SCRATCH, MOTORS_MAX

X_MAX = 13 + MOTORS_MAX  # the full model's state: pos 3, vel 3, quat 4, rate 3, omega


class Model(IntEnum):
    """The plant: the full Newton-Euler body, or the paper's reduced state space."""

    FULL = 0
    PAPER = 1


class Integrator(IntEnum):
    RK4 = 0
    RK2 = 1


class Controller(IntEnum):
    """The two-level structure: sliding-mode laws per axis, or the cascaded PID baseline."""

    SMC = 0
    PID = 1


class Law(IntEnum):
    """One axis's sliding-mode law."""

    SMC = 0  # first order: k sw(S)
    STA = 1  # super-twisting: k1 sqrt|S| sign(S) + integral of k2 sign(S)


class Switching(IntEnum):
    SAT = 0  # the boundary layer sat(S / phi)
    SIGN = 1


class Feedforward(IntEnum):
    NONE = 0
    ORACLE = 1
    ESTIMATED = 2


def offsets(*fields: tuple[str, int]) -> tuple[int, ...]:
    """Start index of each (name, size) field laid end to end, then the total size."""
    starts, at = [], 0
    for _, size in fields:
        starts.append(at)
        at += size
    return (*starts, at)


# ------------------------------------------------------------------ the control block
# ControlOutput's fields in order
(O_THRUST, O_MOMENT, O_U_THRUST, O_U_ANG, O_ATT_SP, O_ATT_RATE, O_SURF, O_D_ACC, O_D_ANG,
 O_SIZE) = offsets(
    ("thrust", 1), ("moment", 3), ("u_thrust", 3), ("u_ang", 3), ("attitude_sp", 3),
    ("attitude_sp_rate", 3), ("surfaces", 6), ("dist_acc_est", 3), ("dist_ang_est", 3))

# ------------------------------------------------------------------ the set point block
# a position target (pos NED m, yaw rad, their rate feed-forwards), and optionally the roll
# and pitch (rad) instead of the horizontal position, and a thrust instead of the altitude
(SP_POS, SP_YAW, SP_VEL_FF, SP_YAW_RATE_FF, SP_ATTITUDE, SP_ROLL, SP_PITCH, SP_THRUST,
 SP_SIZE) = offsets(("pos", 3), ("yaw", 1), ("vel_ff", 3), ("yaw_rate_ff", 1),
                    ("attitude given", 1), ("roll", 1), ("pitch", 1),
                    ("thrust: fraction of the maximum, or < 0 for the altitude law", 1))

# ------------------------------------------------------------------ the statistics block
# relative offsets (mavhexa.core.flight.stats): on, the caller's hold flag and the
# loss-of-control thresholds (m, s, s), then what is added up
(ST_ON, ST_HOLD, ST_LOST_M, ST_LOST_S, ST_CRASH_S, ST_PRIMED, ST_TICKS, ST_HELD, ST_SQ_ALT,
 ST_SQ_YAW, ST_SQ_HORIZ, ST_MAX_ALT, ST_MAX_HORIZ, ST_AIR, ST_SQ_TRACK, ST_MAX_TRACK,
 ST_CHATTER, ST_SATURATED, ST_OFF_S, ST_DOWN_S, ST_LOST, ST_CRASHED, ST_PREV, ST_SIZE) = offsets(
    ("on", 1), ("hold", 1), ("lost m", 1), ("lost s", 1), ("crash s", 1), ("primed", 1),
    ("ticks", 1), ("ticks held", 1), ("sum alt err^2 m^2", 1), ("sum yaw err^2 deg^2", 1),
    ("sum horizontal err^2 m^2", 1), ("peak |alt err| m", 1), ("peak horizontal err m", 1),
    ("ticks off the ground", 1), ("sum err^2 to the shaped reference m^2", 1), ("peak err to the shaped reference m", 1),
    ("sum |d omega_cmd| rad/s", 1), ("ticks saturated", 1), ("off the reference s", 1),
    ("off and on the ground s", 1), ("lost control", 1), ("crashed", 1),
    ("previous omega_cmd", MOTORS_MAX))

# ------------------------------------------------------------------ the sensors block
# relative offsets (mavhexa.core.flight.sensors): this tick's IMU (FRD), barometer and
# magnetometer, the GPS's latest sample (NED) and its schedule, then their own state
(SE_GYRO, SE_ACCEL, SE_BARO, SE_MAG, SE_GPS_POS, SE_GPS_VEL, SE_GPS_FIX, SE_GPS_NEW,
 SE_GPS_T, SE_GPS_NEXT, SE_PEND_POS, SE_PEND_VEL, SE_PEND, SE_CAPTURED, SE_DRIFT, SE_VEL_PREV,
 SE_PRIMED, SE_WALK, SE_SIZE) = offsets(
    ("gyro rad/s", 3), ("accel (specific force) m/s^2", 3), ("baro altitude m", 1),
    ("mag mGauss", 3), ("gps pos m", 3), ("gps vel m/s", 3), ("gps fix: 0 none, 3 3D", 1),
    ("gps sample new this tick", 1), ("gps sample time s", 1), ("next gps sample s", 1),
    ("captured pos", 3), ("captured vel", 3), ("captured", 1), ("captured this tick", 1),
    ("baro drift m", 1), ("previous velocity m/s", 3), ("primed", 1),
    ("bias walk: gyro rad/s 3, accel m/s^2 3", 6))

# ------------------------------------------------------------------ the estimator block
# relative offsets (mavhexa.core.flight.nav): the attitude and gyro bias, per axis north,
# east, down the (position, velocity, accel bias) state and its covariance (6 of each
# symmetric 3x3: 00 01 02 11 12 22), the GPS-derived acceleration, the state captured with the
# GPS sample, the test ratios and flags for the status report
(EK_Q, EK_GBIAS, EK_X, EK_P, EK_GPS_ACC, EK_GPS_VEL_PREV, EK_SNAP, EK_GPS_S, EK_BARO_S,
 EK_RATIOS, EK_ON, EK_SIZE) = offsets(
    ("quat body to NED", 4), ("gyro bias rad/s", 3), ("x: 3 axes of (p, v, b)", 9),
    ("P: 3 axes of 6", 18), ("gps acceleration NED m/s^2", 3), ("previous gps vel", 3),
    ("x at the gps capture", 9), ("time since gps s", 1), ("time since baro s", 1),
    ("test ratios: vel, pos horiz, pos vert, mag", 4), ("started", 1))

# ------------------------------------------------------------------ the state buffer
(S_X, S_XN, S_XT, S_K1, S_K2, S_K3, S_K4, S_KIN, S_SHAPER, S_OUT, S_MIX, S_CMD, S_TRUTH,
 S_ENV, S_FILTER, S_OBS, S_LAW, S_PID, S_SP, S_CLIP, S_ACC, S_FLAGS, S_STATS, S_NAV, S_SENS,
 S_EST, S_SCRATCH, S_SIZE) = offsets(
    ("x", X_MAX),  # the plant state (full model 13 + n, paper 12 + n)
    ("x_new", X_MAX), ("x_tmp", X_MAX), ("k1", X_MAX), ("k2", X_MAX), ("k3", X_MAX),
    ("k4", X_MAX),
    # kin to env: what signals() reports, in one run
    # pos 3, vel 3, quat 4, euler 3, rate_frd 3, euler_rate 3, omega, then the attitude's trig
    ("kin", 19 + MOTORS_MAX + 7),
    ("shapers", 12),  # x, y, z, yaw: (value, rate, acc)
    ("control", O_SIZE),
    ("mix", MIX_OUT),  # omega commands (MOTORS_MAX), achieved wrench 4, scales 3
    ("cmd", MOTORS_MAX),  # the commands after failed rotors are zeroed, rad/s
    ("truth", 6),  # DisturbanceTruth: acc NED 3 m/s^2, ang 3 rad/s^2
    ("env", 9),  # this tick's environment sample: wind 3 m/s, force 3 N, moment 3 N m (NED)
    ("filters", 6),  # roll, pitch command filters: (value, rate, acc)
    ("observers", 14),  # lin, ang: (z 3, estimate 3, started)
    ("sta", 6),  # the super-twisting integrals, x y z roll pitch yaw
    ("pid", 18),  # vel x y z, rate p q r: (integral, previous error, has previous)
    ("setpoint", SP_SIZE),  # see SP_* below
    ("clip", MOTORS_MAX),  # the commands within the rotor speed limits
    ("acc", 3),  # scratch: the outer then the inner loop's accelerations
    ("flags", 5),  # on ground, armed, time s, NaN rejects, mixer saturated
    ("stats", ST_SIZE),  # see ST_* above
    # what the controller flies on (mavhexa.core.flight.nav): the kin block's first six
    # fields and its trig, of the truth or of the estimate
    ("nav", 19 + 7),
    ("sensors", SE_SIZE),  # see SE_* above
    ("estimator", EK_SIZE),  # see EK_* above
    ("mixer scratch", MIX_SCRATCH))
K_POS, K_VEL, K_QUAT, K_EUL, K_RATE, K_EUL_RATE, K_OMEGA = (S_KIN + i
                                                           for i in (0, 3, 6, 10, 13, 16, 19))
K_TRIG = K_OMEGA + MOTORS_MAX  # cos, sin of roll; cos, sin, tan of pitch; cos, sin of yaw
T_CR, T_SR, T_CP, T_SP, T_TP, T_CY, T_SY = (K_TRIG + i for i in range(7))
N_POS, N_VEL, N_QUAT, N_EUL, N_RATE, N_EUL_RATE, N_TRIG = (S_NAV + i
                                                           for i in (0, 3, 6, 10, 13, 16, 19))
N_CR, N_SR, N_CP, N_SP, N_TP, N_CY, N_SY = (N_TRIG + i for i in range(7))
F_GROUND, F_ARMED, F_TIME, F_NAN, F_SATURATED = (S_FLAGS + i for i in range(5))
OBS_LIN, OBS_ANG = S_OBS, S_OBS + 7
SIGNALS_RUN = (S_KIN, S_ENV + 9)  # the contiguous run signals() unpacks

# ------------------------------------------------------------------ the constants buffer
# the sensors' (relative, mavhexa.core.flight.sensors; SI units) and the estimator's noise
(CS_GYRO_RND, CS_GYRO_BIAS, CS_ACC_RND, CS_ACC_BIAS, CS_GPS_ON, CS_GPS_PERIOD, CS_GPS_LAG,
 CS_GPS_RND, CS_GPS_VRND, CS_GPS_GLITCH, CS_BARO_ON, CS_BARO_RND, CS_BARO_DRIFT, CS_BARO_GLITCH,
 CS_MAG_ON, CS_MAG_RND, CS_MAG_OFS, CS_FIELD, CS_R_GPS_POS, CS_R_GPS_VEL, CS_R_BARO, CS_Q_ACC,
 CS_GYRO_WALK, CS_ACC_WALK, CS_SIZE) = offsets(
    ("gyro noise", 1), ("gyro bias", 3), ("accel noise", 1), ("accel bias", 3), ("gps on", 1),
    ("gps period s", 1), ("gps lag s", 1), ("gps noise m", 1), ("gps vel noise", 3),
    ("gps glitch NED m", 3), ("baro on", 1), ("baro noise", 1), ("baro drift m/s", 1),
    ("baro glitch m", 1), ("mag on", 1), ("mag noise", 1), ("mag offsets FRD", 3),
    ("earth field NED mGauss", 3), ("estimator: gps pos variance m^2", 1),
    ("gps vel variance", 1), ("baro variance", 1), ("accel noise density", 1),
    ("gyro bias walk rad/s/sqrt(s)", 1), ("accel bias walk m/s^2/sqrt(s)", 1))

# The plant's own values (1/mass, drag/mass, inertia, damping and the rotors': P_* and the
# rest that only the plant reads) may differ from the controller's model of them (mass,
# drag/mass, inertia, damping, and the rotors' wrench (C_M_ROTORS): what the laws, observers
# and mixer assume): a vehicle flown with a model error. Without one they are equal. A rotor
# block is kT, then each rotor's roll, pitch and yaw coefficients (R_* offsets).
R_KT, R_ROLL, R_PITCH, R_YAW, R_SIZE = offsets(("kT", 1), ("roll k", MOTORS_MAX),
                                               ("pitch k", MOTORS_MAX), ("yaw k", MOTORS_MAX))
(C_MODEL, C_RK2, C_CONTROLLER, C_SWITCH, C_FF, C_N, C_NX, C_MASS, C_GRAV, C_INV_M, C_KDM,
 C_J, C_KR, C_P_KDM, C_P_J, C_P_KR, C_JR, C_INV_TAU, C_W_LO, C_W_HI, C_ROTORS, C_M_ROTORS,
 C_SPIN, C_B, C_DAMP_J, C_MIN_UP, C_TAN_TILT, C_COS_TILT, C_OBS_GAIN,
 C_LAW, C_GAINS, C_PID, C_SHAPERS, C_FILT_W, C_THRUST_MAX, C_FAILED, C_SENSE, C_NAV, C_SENS,
 C_MIXER, C_SIZE) = offsets(
    ("model", 1), ("rk2", 1), ("controller", 1), ("switching", 1), ("feedforward", 1),
    ("rotors", 1), ("state size", 1),
    ("mass", 1), ("gravity", 1), ("plant 1/mass", 1), ("drag/mass", 1), ("inertia", 3),
    ("damping", 1), ("plant drag/mass", 1), ("plant inertia", 3), ("plant damping", 1),
    ("rotor inertia", 1), ("1/tau", 1), ("omega lo", 1), ("omega hi", 1),
    ("plant rotors", R_SIZE), ("model rotors", R_SIZE),
    ("spin", MOTORS_MAX), ("paper b", 3), ("paper -damping/J", 3), ("min up", 1),
    ("tan tilt", 1), ("cos tilt", 1), ("observer gains", 2),
    ("laws", 6),  # x y z roll pitch yaw: Law
    ("gains", 30),  # x y z roll pitch yaw: (lam, k, phi, k1, k2)
    ("pid", 24),  # see P_* below
    ("shapers", 20),  # x y z yaw: (k, rate lo, rate hi, accel max, linear)
    ("filter w", 1), ("thrust max", 1), ("failed", MOTORS_MAX),
    ("sensors on", 1), ("fly on: 0 truth, 1 estimate", 1), ("sensors", CS_SIZE),
    ("mixer", M_SIZE))
C_KT, C_ROLL_K, C_PITCH_K, C_YAW_K = (C_ROTORS + o for o in (R_KT, R_ROLL, R_PITCH, R_YAW))
GAIN_STRIDE = 5
# the PID block: position P, velocity PID, angle P, rate PID, velocity limits
(P_POS_XY, P_POS_Z, P_VEL_XY, P_VEL_Z, P_ANGLE_RP, P_ANGLE_YAW, P_RATE_RP, P_RATE_YAW, P_VMAX_XY,
 P_VMAX_Z, P_SIZE) = offsets(("pos_xy p", 1), ("pos_z p", 1), ("vel_xy", 4), ("vel_z", 4),
                             ("angle_rp p", 1), ("angle_yaw p", 1), ("rate_rp", 4),
                             ("rate_yaw", 4), ("vmax xy", 1), ("vmax z", 1))
assert P_SIZE <= 24

# tick() result bits
NEED_NOISE, NAN_REJECT = 1, 2
