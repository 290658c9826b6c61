import math

import numpy as np
import pytest

from mavhexa.model.environment import EnvSample
from mavhexa.model.plant import FullPlant, PaperPlant
from mavhexa.model.rotors import hover_speed_rad_s
from mavhexa.params import Airframe, Rotor

A, R = Airframe(), Rotor()
CALM = EnvSample((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
WH = hover_speed_rad_s(A)


@pytest.mark.parametrize("plant_cls", [FullPlant, PaperPlant])
def test_hover_trim_holds_still(plant_cls):
    plant = plant_cls(A, R)
    x = plant.initial_state((1.0, 2.0, -10.0), 0.7, WH)
    for _ in range(4000):  # 10 s
        x, ground = plant.step(x, [WH] * 6, CALM, 0.0025)
    k = plant.kinematics(x)
    assert not ground
    assert np.allclose(k.pos_ned_m, (1.0, 2.0, -10.0), atol=1e-6)
    assert np.allclose(k.euler_rad, (0.0, 0.0, 0.7), atol=1e-9)
    assert np.allclose(k.vel_ned_m_s, 0.0, atol=1e-6)


@pytest.mark.parametrize("plant_cls", [FullPlant, PaperPlant])
def test_free_fall_with_linear_drag(plant_cls):
    plant = plant_cls(A, R)
    x = plant.initial_state((0.0, 0.0, -500.0), 0.0, 0.0)
    t, dt = 0.0, 0.01
    while t < 5.0 - 1e-9:
        x, _ = plant.step(x, [0.0] * 6, CALM, dt)
        t += dt
    # m dv/dt = m g - k v  ->  v = (m g / k)(1 - exp(-k t / m))
    k, m, g = A.drag_n_s_m, A.mass_kg, A.gravity_m_s2
    v = m * g / k * (1 - math.exp(-k * t / m))
    z = -500.0 + m * g / k * (t - m / k * (1 - math.exp(-k * t / m)))
    kin = plant.kinematics(x)
    assert kin.vel_ned_m_s[2] == pytest.approx(v, rel=1e-9)
    assert kin.pos_ned_m[2] == pytest.approx(z, rel=1e-9)


def test_free_fall_without_drag_is_g():
    plant = FullPlant(A.replace(drag_n_s_m=0.0), R)
    x = plant.initial_state((0.0, 0.0, -100.0), 0.0, 0.0)
    for _ in range(200):
        x, _ = plant.step(x, [0.0] * 6, CALM, 0.01)
    assert plant.kinematics(x).pos_ned_m[2] == pytest.approx(-100.0 + 0.5 * A.gravity_m_s2 * 4.0, rel=1e-12)


@pytest.mark.parametrize("axis", range(3))
def test_pure_torque_spin_up_against_inertia(axis):
    """A constant body moment, nothing else: rate = M t / J (no gravity, no damping)."""
    a = A.replace(gravity_m_s2=0.0, damping_nm_s_rad=0.0)
    plant = FullPlant(a, R.replace(inertia_kg_m2=0.0))
    moment = [0.0, 0.0, 0.0]
    moment[axis] = 0.002
    env = EnvSample(CALM.wind_ned_m_s, CALM.force_ned_n, tuple(moment))
    x = plant.initial_state((0.0, 0.0, -10.0), 0.0, 0.0)
    # about one axis from rest the body axis stays aligned with the earth axis
    for _ in range(100):
        x, _ = plant.step(x, [0.0] * 6, env, 0.001)
    rate = plant.kinematics(x).rate_frd_rad_s
    expect = 0.002 * 0.1 / a.inertia_kg_m2[axis]
    assert rate[axis] == pytest.approx(expect, rel=1e-9)
    assert np.allclose([r for i, r in enumerate(rate) if i != axis], 0.0, atol=1e-12)


def test_yaw_torque_from_the_rotors_matches_the_table():
    plant = FullPlant(A.replace(gravity_m_s2=0.0, damping_nm_s_rad=0.0), R.replace(inertia_kg_m2=0.0))
    w = [500.0, 400.0, 400.0, 500.0, 400.0, 500.0]  # CCW rotors faster: +yaw
    x = plant.initial_state((0.0, 0.0, -10.0), 0.0, 0.0)
    x[13:] = w
    f = plant.derivative_fn(w, *([(0.0, 0.0, 0.0)] * 3))
    d = f(x)
    kq = A.kq_nm_per_rad2_s2
    assert d[12] == pytest.approx(kq * 3 * (500 ** 2 - 400 ** 2) / A.izz_kg_m2)
    assert d[10] == pytest.approx(0.0, abs=1e-9) and d[11] == pytest.approx(0.0, abs=1e-9)


def test_torque_free_tumble_conserves_energy_and_momentum():
    """Drag and damping off, rotors still: rotational KE and |J w| are invariants."""
    a = A.replace(gravity_m_s2=0.0, damping_nm_s_rad=0.0, drag_n_s_m=0.0, izz_kg_m2=9e-3,
                  iyy_kg_m2=5e-3)
    plant = FullPlant(a, R)
    x = plant.initial_state((0.0, 0.0, -10.0), 0.0, 0.0)
    x[3:6] = [1.0, -2.0, 0.5]
    x[10:13] = [3.0, 0.2, -1.0]
    j = np.array(a.inertia_kg_m2)

    def invariants(x):
        w = np.array(x[10:13])
        c = np.array(plant.kinematics(x).quat)
        from mavhexa.frames import dcm_from_quat
        h_ned = np.array(dcm_from_quat(tuple(c))) @ (j * w)
        return 0.5 * w @ (j * w) + 0.5 * a.mass_kg * np.dot(x[3:6], x[3:6]), h_ned

    e0, h0 = invariants(x)
    for _ in range(2000):
        x, _ = plant.step(x, [0.0] * 6, CALM, 0.001)
    e1, h1 = invariants(x)
    assert e1 == pytest.approx(e0, rel=1e-8)
    assert np.allclose(h1, h0, rtol=1e-7, atol=1e-12)  # angular momentum fixed in the earth frame


def _measured_order(integrator):
    plant = FullPlant(A, R)
    cmd = [520.0, 430.0, 470.0, 500.0, 440.0, 480.0]
    env = EnvSample((2.0, -1.0, 0.0), (1.0, 0.5, -2.0), (0.01, -0.02, 0.005))

    def run(dt):
        x = plant.initial_state((0.0, 0.0, -50.0), 0.3, 450.0)
        x[10:13] = [0.5, -0.3, 0.2]
        for _ in range(int(round(0.4 / dt))):
            x, _ = plant.step(x, cmd, env, dt, integrator)
        return np.array(x)

    ref = run(0.4 / 6400)
    errs = [np.abs(run(dt) - ref).max() for dt in (0.02, 0.01, 0.005)]
    return [math.log2(a / b) for a, b in zip(errs, errs[1:])]


def test_rk4_converges_at_order_four():
    orders = _measured_order("rk4")
    assert all(3.6 < p < 4.4 for p in orders), orders


def test_rk2_converges_at_order_two():
    orders = _measured_order("rk2")
    assert all(1.7 < p < 2.3 for p in orders), orders


@pytest.mark.parametrize("plant_cls", [FullPlant, PaperPlant])
def test_ground_holds_the_vehicle_and_reports_landed(plant_cls):
    plant = plant_cls(A, R)
    x = plant.initial_state((0.0, 0.0, -2.0), 0.4, 0.0)
    x[5] = 3.0  # falling at 3 m/s, then motors off: hits the ground hard
    landed = False
    for _ in range(2000):
        x, landed = plant.step(x, [0.0] * 6, CALM, 0.0025)
        assert x[2] <= 0.0
        assert all(map(math.isfinite, x))
    k = plant.kinematics(x)
    assert landed and k.pos_ned_m[2] == 0.0 and k.vel_ned_m_s == (0.0, 0.0, 0.0)
    assert k.euler_rad[2] == pytest.approx(0.4)
    # full thrust lifts it off again
    x, landed = plant.step(x, [R.omega_max_rad_s] * 6, CALM, 0.0025)
    for _ in range(40):
        x, landed = plant.step(x, [R.omega_max_rad_s] * 6, CALM, 0.0025)
    assert not landed and x[2] < 0.0


def test_motor_lag_is_first_order():
    plant = FullPlant(A, R)
    x = plant.initial_state((0.0, 0.0, -100.0), 0.0, 0.0)
    tau = R.time_constant_s
    for _ in range(int(round(tau / 0.0005))):
        x, _ = plant.step(x, [600.0] * 6, CALM, 0.0005)
    assert plant.kinematics(x).omega_rad_s[0] == pytest.approx(600.0 * (1 - math.exp(-1)), rel=1e-6)


def test_paper_model_matches_the_full_model_near_hover():
    """Small angles, no gyroscopics: both models give the same accelerations."""
    full, paper = FullPlant(A, R.replace(inertia_kg_m2=0.0)), PaperPlant(A, R)
    w = [470.0, 460.0, 468.0, 462.0, 466.0, 464.0]
    env = EnvSample((1.0, 0.0, 0.0), (0.5, 0.2, 0.1), (0.001, 0.002, 0.0005))
    xf = full.initial_state((0, 0, -10), 0.2, 0.0)
    xf[13:] = w
    xp = paper.initial_state((0, 0, -10), 0.2, 0.0)
    df = full.derivative_fn(w, *env.__getattribute__('wind_ned_m_s') and (env.wind_ned_m_s, env.force_ned_n, env.moment_ned_nm))(xf)
    dp = paper.derivative_fn(w, env.wind_ned_m_s, env.force_ned_n, env.moment_ned_nm)(xp)
    assert np.allclose(df[3:6], dp[3:6], rtol=1e-12)
    # body angular acceleration at rest about yaw 0.2: paper uses earth-axis moments directly
    assert dp[9:12] == pytest.approx(df[10:13], rel=0.25)
