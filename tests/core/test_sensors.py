"""The simulated sensors and the estimator, against their parameters: the IMU, barometer and
magnetometer noise is uniform in +-amplitude about the bias, the barometer drifts and glitches,
the GPS samples at its rate the truth of its lag ago (and stops without a fix), the noise is the
seed's, the estimator converges from a wrong state and refuses a GPS glitch, and a vehicle that
flies on the truth flies the same with its sensors on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavhexa.core.batch import Batch
from mavhexa.core.flight import layout as L
from mavhexa.core.flight.environment import ES_SENSOR_RNG
from mavhexa.core.flight.nav import BARO_RESET_S, GPS_RESET_S, KP_MAG
from mavhexa.core.flight.pack import EARTH_FIELD_NED_MGAUSS
from mavhexa.core.model.environment import Environment
from mavhexa.core.params import Config, EnvironmentParams
from mavhexa.core.vehicle import Setpoint, Vehicle

DT = 1.0 / 400.0  # s, the default rate
START = (0.0, 0.0, -10.0)
HOVER = Setpoint(START, 0.0)
AWAY = Setpoint((30.0, 10.0, -15.0), 0.0)  # far enough to fly at a few m/s for seconds
LIGHT = EnvironmentParams(wind_speed_m_s=2.0, wind_from_rad=0.5, turbulence_w20_m_s=2.0)
QUIET = dict(gyro_noise_rad_s=0.0, accel_noise_m_s2=0.0, baro_noise_m=0.0, mag_noise_mgauss=0.0)
NOISY = dict(gyro_noise_rad_s=0.01, accel_noise_m_s2=0.1, baro_noise_m=0.5, mag_noise_mgauss=5.0)
BIASES = dict(gyro_bias_frd_rad_s=(0.002, -0.003, 0.001), accel_bias_frd_m_s2=(0.05, -0.02, 0.1),
              mag_offset_frd_mgauss=(20.0, -10.0, 5.0))


def vehicle(navigation="truth", seed=3, env=None, sensors=True, **sensor_params):
    """A vehicle hovering at 10 m with these sensor parameters, and its environment."""
    cfg = Config() if env is None else Config().replace(environment=env)
    cfg = cfg.replace(sensors=cfg.sensors.replace(navigation=navigation, **sensor_params))
    return (Vehicle(cfg, START, 0.0, hovering=True, sensors=sensors),
            Environment(cfg.environment, np.random.default_rng(seed)))


def set_sensors(v, **changes):
    """Change sensor parameters in flight."""
    v.set_config(v.config.replace(sensors=v.config.sensors.replace(**changes)))


def switch(v, on):
    """gps_enable's value for on/off, of the parameter's own type (a bool or a 0/1 int)."""
    return type(v.config.sensors.gps_enable)(on)


def errors(v):
    """The estimate less the truth: position (m), velocity (m/s), attitude (deg, wrapped)."""
    e, k = v.estimate(), v.kin
    pos = np.subtract(e.pos_ned_m, k.pos_ned_m)
    vel = np.subtract(e.vel_ned_m_s, k.vel_ned_m_s)
    att = np.degrees((np.subtract(e.euler_rad, k.euler_rad) + math.pi) % (2 * math.pi) - math.pi)
    return pos, vel, att


def fly(v, env, seconds, setpoint=HOVER):
    for _ in range(round(seconds / DT)):
        v.step(DT, setpoint, env)


def uniform_ok(noise, bias, amplitude):
    """``noise`` (ticks x axes) is white uniform noise in +-amplitude about ``bias``."""
    n = len(noise)
    centred = noise - np.asarray(bias)
    assert np.all(np.abs(centred) <= amplitude * (1 + 1e-9))
    assert np.all(np.abs(centred).max(axis=0) > 0.99 * amplitude)  # and it fills the range
    assert np.allclose(noise.mean(axis=0), bias, atol=0.03 * amplitude)  # 3.3 sigma of the mean
    assert np.allclose(noise.std(axis=0) / (amplitude / math.sqrt(3.0)), 1.0, atol=0.03)
    for axis in range(noise.shape[1]):
        c = centred[:, axis] - centred[:, axis].mean()
        assert abs(c[1:] @ c[:-1]) / (c @ c) < 5.0 / math.sqrt(n)  # white: no lag-1 correlation


# --------------------------------------------------------------------------- IMU, baro, mag


def test_imu_baro_and_mag_noise_is_uniform_about_the_bias_with_the_configured_amplitude():
    """On the truth, a noisy vehicle and a noise-free one with the same seed fly the same bits, so
    their sensors' difference is the bias plus the noise alone: mean the bias, std amplitude/sqrt3,
    within +-amplitude, white. The noise-free sensors are the truth itself (body rates, altitude,
    the earth's field in the body frame, the specific force (0, 0, -g) at a steady hover). Half the
    amplitudes give exactly half the noise: every tick draws the same numbers."""
    noisy, env_n = vehicle(**NOISY, **BIASES)
    half, env_h = vehicle(**{k: 0.5 * a for k, a in NOISY.items()}, **BIASES)
    clean, env_c = vehicle(**QUIET)
    fly(noisy, env_n, 1.0), fly(half, env_h, 1.0), fly(clean, env_c, 1.0)
    rows = {"gyro": [], "accel": [], "baro": [], "mag": [], "half": []}
    truth_err = {"gyro": 0.0, "accel": 0.0, "baro": 0.0, "mag": 0.0}
    g = clean.c[L.C_GRAV]
    for _ in range(4000):  # 10 s
        for v, env in ((noisy, env_n), (half, env_h), (clean, env_c)):
            v.step(DT, HOVER, env)
        assert noisy.kin == clean.kin == half.kin
        n, h, c, k = noisy.sensors(), half.sensors(), clean.sensors(), clean.kin
        rows["gyro"].append(np.subtract(n.gyro_frd_rad_s, c.gyro_frd_rad_s))
        rows["accel"].append(np.subtract(n.accel_frd_m_s2, c.accel_frd_m_s2))
        rows["baro"].append([n.baro_alt_m - c.baro_alt_m])
        rows["mag"].append(np.subtract(n.mag_frd_mgauss, c.mag_frd_mgauss))
        rows["half"].append(np.subtract(h.gyro_frd_rad_s, c.gyro_frd_rad_s)
                            - BIASES["gyro_bias_frd_rad_s"])
        for key, error in (("gyro", np.subtract(c.gyro_frd_rad_s, k.rate_frd_rad_s)),
                           ("accel", np.subtract(c.accel_frd_m_s2, (0.0, 0.0, -g))),
                           ("baro", c.baro_alt_m + k.pos_ned_m[2]),
                           ("mag", np.subtract(c.mag_frd_mgauss, EARTH_FIELD_NED_MGAUSS))):
            truth_err[key] = max(truth_err[key], float(np.max(np.abs(error))))
    assert truth_err["gyro"] == 0.0 and truth_err["baro"] == 0.0
    assert truth_err["accel"] < 1e-9 and truth_err["mag"] < 1e-9  # level, heading north
    gyro, accel, baro, mag = (np.array(rows[key]) for key in ("gyro", "accel", "baro", "mag"))
    uniform_ok(gyro, BIASES["gyro_bias_frd_rad_s"], NOISY["gyro_noise_rad_s"])
    uniform_ok(accel, BIASES["accel_bias_frd_m_s2"], NOISY["accel_noise_m_s2"])
    uniform_ok(baro, (0.0,), NOISY["baro_noise_m"])
    uniform_ok(mag, BIASES["mag_offset_frd_mgauss"], NOISY["mag_noise_mgauss"])
    full = gyro - BIASES["gyro_bias_frd_rad_s"]
    assert np.allclose(np.array(rows["half"]), 0.5 * full, rtol=0.0, atol=1e-12)
    assert np.corrcoef(full.T)[np.triu_indices(3, 1)].max() < 0.05  # the axes are independent


def test_baro_drift_grows_the_error_linearly_and_a_glitch_offsets_it():
    """The barometer's error is glitch + drift rate x time (exactly, without noise); with noise a
    straight-line fit recovers both."""
    drift, glitch = 0.5, 2.0
    exact, env_e = vehicle(baro_noise_m=0.0, baro_drift_m_s=drift, baro_glitch_m=glitch)
    noisy, env_n = vehicle(baro_noise_m=0.5, baro_drift_m_s=drift, baro_glitch_m=glitch)
    t, err_exact, err_noisy = [], [], []
    for _ in range(4000):  # 10 s
        exact.step(DT, HOVER, env_e), noisy.step(DT, HOVER, env_n)
        t.append(exact.time_s)
        err_exact.append(exact.sensors().baro_alt_m + exact.kin.pos_ned_m[2])
        err_noisy.append(noisy.sensors().baro_alt_m + noisy.kin.pos_ned_m[2])
    t = np.array(t)
    assert np.allclose(err_exact, glitch + drift * t, rtol=0.0, atol=1e-9)
    slope, intercept = np.polyfit(t, err_noisy, 1)
    assert slope == pytest.approx(drift, rel=0.02)  # the fit's sigma: 0.3 % of it
    assert intercept == pytest.approx(glitch, abs=0.03)
    resid = np.array(err_noisy) - glitch - drift * t
    assert np.abs(resid).max() <= 0.5 + 1e-9


# --------------------------------------------------------------------------- GPS


@pytest.mark.parametrize(("rate_hz", "lag_s"), [(5.0, 0.1), (10.0, 0.05), (50.0, 0.0)])
def test_gps_samples_arrive_at_its_rate_with_a_3d_fix(rate_hz, lag_s):
    """Over 10 s (after the first second: the start's sample is off the schedule), rate x 10 new
    samples, one period apart, each published on its tick, fix 3 throughout."""
    v, env = vehicle(gps_rate_hz=rate_hz, gps_lag_s=lag_s)
    fly(v, env, 1.0, AWAY)
    times, fixes = [v.sensors().gps_time_s], set()
    for _ in range(4000):
        v.step(DT, AWAY, env)
        s = v.sensors()
        fixes.add(s.gps_fix)
        if s.gps_time_s != times[-1]:
            assert s.gps_time_s == v.time_s
            times.append(s.gps_time_s)
    assert fixes == {3}
    assert len(times) - 1 == round(10.0 * rate_hz)
    assert np.allclose(np.diff(times), 1.0 / rate_hz, rtol=0.0, atol=1e-9)


@pytest.mark.parametrize(("rate_hz", "lag_s"), [(5.0, 0.1), (10.0, 0.05)])
def test_each_gps_sample_is_the_truth_of_its_lag_ago(rate_hz, lag_s):
    """Flying to a set point 30 m away (a few m/s), each GPS position and velocity is the truth
    recorded gps_lag_s before the sample's time, bit for bit (no GPS noise), not the truth now.
    (The first sample, at start, is the truth then.)"""
    v, env = vehicle(gps_rate_hz=rate_hz, gps_lag_s=lag_s)
    times, pos, vel, samples = [], [], [], []
    for _ in range(4000):
        v.step(DT, AWAY, env)
        s = v.sensors()
        times.append(v.time_s), pos.append(v.kin.pos_ned_m), vel.append(v.kin.vel_ned_m_s)
        if not samples or s.gps_time_s != samples[-1].gps_time_s:
            samples.append(s)
    times = np.array(times)
    assert samples[0].gps_pos_ned_m == pos[0]
    lead = []
    for s in samples[1:]:
        now = int(np.argmin(np.abs(times - s.gps_time_s)))
        then = int(np.argmin(np.abs(times - (s.gps_time_s - lag_s))))
        assert times[then] == pytest.approx(s.gps_time_s - lag_s, abs=1e-9)
        assert s.gps_pos_ned_m == pos[then] and s.gps_vel_ned_m_s == vel[then]
        lead.append(np.max(np.abs(np.subtract(pos[now], s.gps_pos_ned_m))))
    assert max(lead) > 0.2  # the truth moved on meanwhile (about speed x lag)


def test_gps_noise_and_glitch_are_about_the_lagged_truth():
    """GPS position noise is uniform in +-gps_noise_m about the truth plus the glitch, velocity
    noise in +-gps_vel_noise_m_s per axis (at 50 Hz, no lag, for many samples)."""
    noise, vel_noise, glitch = 1.0, (0.2, 0.3, 0.1), (1.0, -2.0, 0.5)
    v, env = vehicle(gps_rate_hz=50.0, gps_lag_s=0.0, gps_noise_m=noise,
                     gps_vel_noise_m_s=vel_noise, gps_glitch_ned_m=glitch)
    fly(v, env, 0.1, AWAY)
    dp, dv = [], []
    for _ in range(4000):
        v.step(DT, AWAY, env)
        s = v.sensors()
        if s.gps_time_s == v.time_s:
            dp.append(np.subtract(s.gps_pos_ned_m, v.kin.pos_ned_m))
            dv.append(np.subtract(s.gps_vel_ned_m_s, v.kin.vel_ned_m_s))
    assert len(dp) == 500
    dp, dv = np.array(dp), np.array(dv)
    assert np.all(np.abs(dp - glitch) <= noise * (1 + 1e-9))
    assert np.allclose(dp.mean(axis=0), glitch, atol=0.1 * noise)  # 3.8 sigma of the mean
    assert np.allclose(dp.std(axis=0) / (noise / math.sqrt(3.0)), 1.0, atol=0.07)
    assert np.all(np.abs(dv) <= np.array(vel_noise) * (1 + 1e-9))
    assert np.allclose(dv.std(axis=0) / (np.array(vel_noise) / math.sqrt(3.0)), 1.0, atol=0.07)


def test_gps_off_loses_the_fix_and_keeps_the_last_sample_and_comes_back():
    """gps_enable False in flight: from the next sample due the fix is 0 and the position and its
    time stop updating, while the estimator's time since the GPS grows; turned on again, samples
    come at the rate with fix 3."""
    v, env = vehicle(navigation="estimate")
    fly(v, env, 2.0)
    last = v.sensors()
    assert last.gps_fix == 3
    set_sensors(v, gps_enable=switch(v, False))
    fly(v, env, 0.2 + DT)  # the next sample is due within one period
    off = v.sensors()
    assert off.gps_fix == 0
    assert (off.gps_pos_ned_m, off.gps_vel_ned_m_s, off.gps_time_s) == (
        last.gps_pos_ned_m, last.gps_vel_ned_m_s, last.gps_time_s)
    ages = []
    for _ in range(4):
        fly(v, env, 1.0)
        s = v.sensors()
        assert s.gps_fix == 0 and s[4:] == off[4:]  # the GPS fields: unchanged
        ages.append(v.estimate().gps_age_s)
    assert ages[-1] == pytest.approx(v.time_s - last.gps_time_s, abs=1e-6)
    assert np.allclose(np.diff(ages), 1.0)
    set_sensors(v, gps_enable=switch(v, True))
    times = set()
    for _ in range(400):
        v.step(DT, HOVER, env)
        assert v.sensors().gps_fix in (0, 3)
        times.add(v.sensors().gps_time_s)
    assert v.sensors().gps_fix == 3 and len(times - {last.gps_time_s}) == 5
    assert v.estimate().gps_age_s < 0.2


# --------------------------------------------------------------------------- determinism


def test_the_same_seed_gives_the_same_sensors_and_estimate_bit_for_bit():
    """Two vehicles flying on the estimate in turbulence with the same environment seed see the
    same samples and estimates on every tick, also as a row of a batch of other seeds; another
    seed gives other noise from the first tick."""
    params = dict(navigation="estimate", env=LIGHT, gps_noise_m=0.5, **NOISY)
    a, env_a = vehicle(seed=7, **params)
    b, env_b = vehicle(seed=7, **params)
    other, env_o = vehicle(seed=8, **params)
    sp = Setpoint((2.0, 1.0, -11.0), 0.3)
    for i in range(2000):
        a.step(DT, sp, env_a), b.step(DT, sp, env_b), other.step(DT, sp, env_o)
        assert a.sensors() == b.sensors() and a.estimate() == b.estimate() and a.kin == b.kin
        if i == 0:
            assert other.sensors().gyro_frd_rad_s != a.sensors().gyro_frd_rad_s
    assert other.sensors() != a.sensors() and other.estimate() != a.estimate()
    cfg = a.config
    batch = Batch([cfg] * 3, seeds=[8, 7, 9], pos_ned_m=[START] * 3, hovering=True)
    batch.set_setpoints(pos_ned_m=[sp.pos_ned_m] * 3, yaw_rad=[sp.yaw_rad] * 3)
    batch.step(2000)
    row = batch.vehicles[1]
    assert row.sensors() == a.sensors() and row.estimate() == a.estimate() and row.kin == a.kin
    assert batch.vehicles[0].sensors() == other.sensors()


# --------------------------------------------------------------------------- the estimator


def corrupt(v, north_m=0.0, yaw_rad=0.0):
    """Move the started estimate's position north and turn its attitude about the down axis."""
    st, e = v.st, L.S_EST
    assert st[e + L.EK_ON] == 1.0
    st[e + L.EK_X + 3 * 0] += north_m  # axis 0 (north): (p, v, b)
    w, x, y, z = st[e + L.EK_Q:e + L.EK_Q + 4]
    c, s = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)  # (c, 0, 0, s) x q: a yaw in NED
    st[e + L.EK_Q:e + L.EK_Q + 4] = (c * w - s * z, c * x - s * y, c * y + s * x, c * z + s * w)


def test_the_estimate_converges_from_a_wrong_position_and_heading():
    """Flying on the estimate, an estimate put 5 m north and 30 deg off in yaw: the GPS position is
    refused by the gate (ratio > 1) until GPS_RESET_S without a fusion, when the state is reset to
    the GPS (error < 0.2 m from then on); the heading error decays at the magnetometer's gain
    KP_MAG and is below 2 deg within 12 s (measured: 1.7 deg after 10 s)."""
    v, env = vehicle(navigation="estimate")
    fly(v, env, 2.0)
    corrupt(v, 5.0, math.radians(30.0))
    t0 = v.time_s
    t, pos, yaw, ratio = [], [], [], []
    for _ in range(round(14.0 / DT)):
        v.step(DT, HOVER, env)
        p, _, att = errors(v)
        t.append(v.time_s - t0), pos.append(np.linalg.norm(p)), yaw.append(abs(att[2]))
        ratio.append(v.estimate().ratios[1])
    t, pos, yaw, ratio = map(np.array, (t, pos, yaw, ratio))
    assert yaw[0] == pytest.approx(30.0, abs=0.5) and pos[0] == pytest.approx(5.0, abs=0.05)
    early = t < GPS_RESET_S - 0.3
    assert ratio[early & (t > 0.2)].min() > 1.0 and pos[early].min() > 4.5  # refused: no jump
    assert np.all(pos[t > GPS_RESET_S + 0.5] < 0.2)  # reset to the GPS
    assert np.all(yaw[t > 12.0] < 2.0)
    at = lambda s: yaw[int(np.argmin(np.abs(t - s)))]  # noqa: E731
    assert at(4.0) / at(1.0) == pytest.approx(math.exp(-3.0 * KP_MAG), rel=0.1)


def test_a_small_position_error_is_fused_away_within_the_gate():
    """An estimate 1 m off (inside the gate): every GPS sample is fused (ratio < 1), and the error
    falls below 0.2 m within 6 s (measured: 0.2 m after 4 s, 0.05 m after 8 s)."""
    v, env = vehicle(navigation="estimate")
    fly(v, env, 2.0)
    corrupt(v, 1.0)
    t, pos = [], []
    for _ in range(round(10.0 / DT)):
        v.step(DT, HOVER, env)
        e = v.estimate()
        assert e.ratios[1] < 1.0 and e.gps_age_s <= 0.2 + 1e-9
        t.append(v.time_s), pos.append(np.linalg.norm(errors(v)[0]))
    t, pos = np.array(t) - t[0], np.array(pos)
    assert pos[0] > 0.9
    assert np.all(pos[t > 6.0] < 0.2) and np.all(pos[t > 9.0] < 0.1)


def test_the_roll_and_pitch_gyro_biases_are_learnt():
    """A constant roll and pitch gyro bias (5 mrad/s each): the attitude filter's integral learns
    it (time constant about 10 s: within 2 % after 60 s) and the roll and pitch errors vanish."""
    bias = (0.005, -0.005, 0.0)
    v, env = vehicle(navigation="estimate", gyro_bias_frd_rad_s=bias)
    fly(v, env, 60.0)
    assert np.allclose(v.estimate().gyro_bias_frd_rad_s, bias, rtol=0.0, atol=1e-4)
    assert np.abs(errors(v)[2]).max() < 0.05


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_at_a_steady_hover_the_estimate_stays_close_to_the_truth(seed):
    """Default sensors, light wind and turbulence, flying on the estimate, 10 s after 2 s settling:
    position within 0.15 m (horizontal 0.02 m: no GPS noise by default), velocity 0.4 m/s,
    attitude 0.3 deg, and every test ratio below 1 (measured over seeds 1-4, calm or light: at
    most 0.05 m, 0.001 m, 0.21 m/s (vertical, the barometer's noise), 0.12 deg)."""
    v, env = vehicle(navigation="estimate", seed=seed, env=LIGHT)
    fly(v, env, 2.0)
    worst = np.zeros(4)
    for _ in range(4000):
        v.step(DT, HOVER, env)
        pos, vel, att = errors(v)
        worst = np.maximum(worst, (np.linalg.norm(pos), np.linalg.norm(pos[:2]),
                                   np.linalg.norm(vel), np.abs(att).max()))
        assert max(v.estimate().ratios) < 1.0
    assert np.all(worst < (0.15, 0.02, 0.4, 0.3)), worst
    assert np.linalg.norm(np.subtract(v.kin.pos_ned_m, START)) < 0.3


@pytest.mark.parametrize("glitch", [(10.0, 0.0, 0.0), (3.0, 4.0, 0.0)])
def test_a_gps_glitch_is_refused_then_the_state_is_reset_to_it(glitch):
    """A horizontal gps_glitch_ned_m jump set in flight: its first sample's horizontal test ratio
    is above 1, and the position estimate does not move by it (nor does the vehicle) until
    GPS_RESET_S without a fusion, when the state is reset to the GPS: the glitched position."""
    v, env = vehicle(navigation="estimate")
    fly(v, env, 2.0)
    before, t0 = v.estimate().pos_ned_m, v.sensors().gps_time_s
    set_sensors(v, gps_glitch_ned_m=glitch)
    while v.sensors().gps_time_s == t0:
        v.step(DT, HOVER, env)
    first = v.estimate()
    assert first.ratios[1] > 1.0  # the larger axis's innovation / (5 sigma)
    sigma = math.sqrt(v.c[L.C_SENS + L.CS_R_GPS_POS] + first.pos_var_m2[0])
    assert first.ratios[1] == pytest.approx(max(map(abs, glitch[:2])) / (5.0 * sigma), rel=0.05)
    while v.time_s < t0 + GPS_RESET_S - 0.2:
        v.step(DT, HOVER, env)
        e = v.estimate()
        assert np.linalg.norm(np.subtract(e.pos_ned_m, before)) < 0.1
        assert np.linalg.norm(np.subtract(v.kin.pos_ned_m, START)) < 0.1
    assert e.ratios[1] > 1.0 and e.gps_age_s > GPS_RESET_S - 0.5
    fly(v, env, 0.6)
    assert np.allclose(np.subtract(v.estimate().pos_ned_m, v.kin.pos_ned_m), glitch, atol=0.1)


def test_a_vertical_gps_glitch_leaves_the_height_to_the_barometer():
    """A 10 m vertical GPS glitch is refused on every sample and never resets the state: the
    horizontal position keeps fusing and the height estimate stays on the barometer's."""
    v, env = vehicle(navigation="estimate")
    fly(v, env, 2.0)
    set_sensors(v, gps_glitch_ned_m=(0.0, 0.0, 10.0))
    for _ in range(round(8.0 / DT)):
        v.step(DT, HOVER, env)
        assert v.estimate().gps_age_s <= 0.2 + 1e-9
        assert np.linalg.norm(errors(v)[0]) < 0.15
    assert abs(v.kin.pos_ned_m[2] - START[2]) < 0.1


# --------------------------------------------------------------------------- truth


def test_flying_on_the_truth_is_the_same_with_the_sensors_on():
    """navigation truth: a vehicle running noisy sensors and the estimator flies, in turbulence to
    a moving set point, the truth trajectory of one without them, bit for bit; without them its
    sensors and estimate stay empty, and the turbulence's state is the same."""
    params = dict(env=LIGHT, gps_noise_m=1.0, **NOISY, **BIASES)
    on, env_on = vehicle(seed=5, sensors=True, **params)
    off, env_off = vehicle(seed=5, sensors=False, **params)
    moving = Setpoint(START, 0.0, (2.0, 0.0, -0.5), 0.2)  # the core moves it on at these rates
    for _ in range(2000):
        on.step(DT, moving, env_on), off.step(DT, moving, env_off)
        assert on.kin == off.kin
    assert on.signals() == off.signals() and on.kin.pos_ned_m[0] > 5.0  # it went north
    assert np.array_equal(env_on.es[:ES_SENSOR_RNG], env_off.es[:ES_SENSOR_RNG])  # turbulence
    assert on.estimate().started and not off.estimate().started
    assert off.sensors().gps_fix == 0 and off.sensors().gyro_frd_rad_s == (0.0, 0.0, 0.0)
    assert on.sensors().gps_fix == 3


def test_the_bias_walks_by_its_amplitude_times_the_root_of_the_time_and_the_samples_carry_it():
    """SIM_GYR1_WALK, SIM_ACC1_WALK: each tick's step has a standard deviation of
    amplitude x sqrt(dt); the walk is in the samples (a noise-free run: sample = truth + walk)."""
    v, env = vehicle(**QUIET, gyro_walk_rad_s=0.01, accel_walk_m_s2=0.05)
    s = L.S_SENS + L.SE_WALK
    walks, gyro_less_truth = [], []
    for _ in range(4000):
        before = v.st[s:s + 6].copy()
        v.step(DT, HOVER, env)
        walks.append(v.st[s:s + 6] - before)
        gyro_less_truth.append(np.subtract(v.sensors().gyro_frd_rad_s, v.kin.rate_frd_rad_s) - before[:3])
    steps = np.array(walks)
    assert np.std(steps[:, :3]) == pytest.approx(0.01 * math.sqrt(DT), rel=0.03)
    assert np.std(steps[:, 3:]) == pytest.approx(0.05 * math.sqrt(DT), rel=0.03)
    assert np.max(np.abs(gyro_less_truth)) < 1e-12  # this tick's gyro carries the walk before it
    quiet, env2 = vehicle(**QUIET)
    fly(quiet, env2, 1.0)
    assert not quiet.st[s:s + 6].any()  # no walk by default


def test_a_barometer_jump_is_refused_then_after_five_seconds_the_height_is_the_barometers():
    """A 50 m SIM_BARO_GLITCH: beyond the gate, so the height holds on the GPS's; after
    BARO_RESET_S of refusals it is reset to the barometer (as an EKF follows its height source)."""
    v, env = vehicle(navigation="estimate")
    fly(v, env, 2.0)
    set_sensors(v, baro_glitch_m=50.0)
    fly(v, env, BARO_RESET_S - 0.5)
    assert v.estimate().ratios[2] > 1.0  # refused
    assert abs(v.estimate().pos_ned_m[2] - v.kin.pos_ned_m[2]) < 0.5
    fly(v, env, 1.0)
    assert abs(v.estimate().pos_ned_m[2] - (v.kin.pos_ned_m[2] - 50.0)) < 1.0  # the barometer's now
