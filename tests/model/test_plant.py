"""The core's plant on its own: hover trim, free fall, torques, invariants, orders, ground."""

import math

import numpy as np
import pytest

from mavhexa.core.flight import plant as core
from mavhexa.core.flight.layout import C_NX, F_GROUND, S_CLIP, S_CMD, S_ENV, S_K1, S_X
from mavhexa.core.flight.pack import constants, initial_state
from mavhexa.core.model.rotors import hover_speed_rad_s
from mavhexa.core.params import Airframe, Config, Rotor, Simulation
from mavhexa.core.vehicle import Vehicle

A, R = Airframe(), Rotor()
CALM = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # wind m/s, force N, moment N m (NED)
WH = hover_speed_rad_s(A)


class Plant:
    """One model's plant stepped alone: a state buffer under held rotor commands."""

    def __init__(self, model: str, airframe: Airframe = A, rotor: Rotor = R) -> None:
        self.cfg = Config(airframe=airframe, rotor=rotor, sim=Simulation(model=model))
        self.c = constants(self.cfg)
        self.nx = int(self.c[C_NX])

    def initial_state(self, pos, yaw, omega):
        """A state buffer; ``x(st)`` is its plant state (a view)."""
        return initial_state(self.c, pos, yaw, omega, on_ground=False)

    def x(self, st):
        return st[S_X:S_X + self.nx]

    def step(self, st, cmd, env=CALM, dt=0.0025, integrator="rk4") -> bool:
        """Advance by dt under ``cmd`` (rad/s) and ``env``; True when resting on the ground."""
        self.c[1] = integrator == "rk2"  # C_RK2
        st[S_CMD:S_CMD + len(cmd)] = cmd
        st[S_ENV:S_ENV + 9] = (*env[0], *env[1], *env[2])
        assert core.step(st, self.c, dt)
        core.kinematics(st, self.c)
        return bool(st[F_GROUND])

    def kin(self, st):
        v = Vehicle.__new__(Vehicle)
        v.st, v.motors, v._kin = st, self.cfg.airframe.motors, None
        return v.kin

    def derivative(self, st, cmd, env=CALM):
        """d(x)/dt at the buffer's state under ``cmd`` (as held by a step)."""
        st[S_CLIP:S_CLIP + len(cmd)] = cmd
        st[S_ENV:S_ENV + 9] = (*env[0], *env[1], *env[2])
        core.deriv(st, S_X, S_K1, self.c, *core.rotor_wrench(st, S_CLIP, self.c))
        return st[S_K1:S_K1 + self.nx].copy()


@pytest.mark.parametrize("model", ["full", "paper"])
def test_hover_trim_holds_still(model):
    plant = Plant(model)
    st = plant.initial_state((1.0, 2.0, -10.0), 0.7, WH)
    for _ in range(4000):  # 10 s
        ground = plant.step(st, [WH] * 6)
    k = plant.kin(st)
    assert not ground
    assert np.allclose(k.pos_ned_m, (1.0, 2.0, -10.0), atol=1e-6)
    assert np.allclose(k.euler_rad, (0.0, 0.0, 0.7), atol=1e-9)
    assert np.allclose(k.vel_ned_m_s, 0.0, atol=1e-6)


@pytest.mark.parametrize("model", ["full", "paper"])
def test_free_fall_with_linear_drag(model):
    plant = Plant(model)
    st = plant.initial_state((0.0, 0.0, -500.0), 0.0, 0.0)
    t, dt = 0.0, 0.01
    while t < 5.0 - 1e-9:
        plant.step(st, [0.0] * 6, dt=dt)
        t += dt
    # m dv/dt = m g - k v  ->  v = (m g / k)(1 - exp(-k t / m))
    k, m, g = A.drag_n_s_m, A.mass_kg, A.gravity_m_s2
    v = m * g / k * (1 - math.exp(-k * t / m))
    z = -500.0 + m * g / k * (t - m / k * (1 - math.exp(-k * t / m)))
    kin = plant.kin(st)
    assert kin.vel_ned_m_s[2] == pytest.approx(v, rel=1e-9)
    assert kin.pos_ned_m[2] == pytest.approx(z, rel=1e-9)


def test_free_fall_without_drag_is_g():
    plant = Plant("full", A.replace(drag_n_s_m=0.0))
    st = plant.initial_state((0.0, 0.0, -100.0), 0.0, 0.0)
    for _ in range(200):
        plant.step(st, [0.0] * 6, dt=0.01)
    assert plant.kin(st).pos_ned_m[2] == pytest.approx(-100.0 + 0.5 * A.gravity_m_s2 * 4.0, rel=1e-12)


@pytest.mark.parametrize("axis", range(3))
def test_pure_torque_spin_up_against_inertia(axis):
    """A constant body moment, nothing else: rate = M t / J (no gravity, no damping)."""
    a = A.replace(gravity_m_s2=0.0, damping_nm_s_rad=0.0)
    plant = Plant("full", a, R.replace(inertia_kg_m2=0.0))
    moment = [0.0, 0.0, 0.0]
    moment[axis] = 0.002
    env = (CALM[0], CALM[1], tuple(moment))
    st = plant.initial_state((0.0, 0.0, -10.0), 0.0, 0.0)
    # about one axis from rest the body axis stays aligned with the earth axis
    for _ in range(100):
        plant.step(st, [0.0] * 6, env, 0.001)
    rate = plant.kin(st).rate_frd_rad_s
    expect = 0.002 * 0.1 / a.inertia_kg_m2[axis]
    assert rate[axis] == pytest.approx(expect, rel=1e-9)
    assert np.allclose([r for i, r in enumerate(rate) if i != axis], 0.0, atol=1e-12)


def test_yaw_torque_from_the_rotors_matches_the_table():
    plant = Plant("full", A.replace(gravity_m_s2=0.0, damping_nm_s_rad=0.0), R.replace(inertia_kg_m2=0.0))
    w = [500.0, 400.0, 400.0, 500.0, 400.0, 500.0]  # CCW rotors faster: +yaw
    st = plant.initial_state((0.0, 0.0, -10.0), 0.0, 0.0)
    plant.x(st)[13:] = w
    d = plant.derivative(st, w)
    kq = A.kq_nm_per_rad2_s2
    assert d[12] == pytest.approx(kq * 3 * (500 ** 2 - 400 ** 2) / A.izz_kg_m2)
    assert d[10] == pytest.approx(0.0, abs=1e-9) and d[11] == pytest.approx(0.0, abs=1e-9)


def test_torque_free_tumble_conserves_energy_and_momentum():
    """Drag and damping off, rotors still: rotational KE and |J w| are invariants."""
    a = A.replace(gravity_m_s2=0.0, damping_nm_s_rad=0.0, drag_n_s_m=0.0, izz_kg_m2=9e-3,
                  iyy_kg_m2=5e-3)
    plant = Plant("full", a)
    st = plant.initial_state((0.0, 0.0, -10.0), 0.0, 0.0)
    x = plant.x(st)
    x[3:6] = [1.0, -2.0, 0.5]
    x[10:13] = [3.0, 0.2, -1.0]
    j = np.array(a.inertia_kg_m2)

    def invariants():
        from mavhexa.core.frames import dcm_from_quat
        w = np.array(x[10:13])
        h_ned = np.array(dcm_from_quat(tuple(x[6:10]))) @ (j * w)
        return 0.5 * w @ (j * w) + 0.5 * a.mass_kg * np.dot(x[3:6], x[3:6]), h_ned

    e0, h0 = invariants()
    for _ in range(2000):
        plant.step(st, [0.0] * 6, dt=0.001)
    e1, h1 = invariants()
    assert e1 == pytest.approx(e0, rel=1e-8)
    assert np.allclose(h1, h0, rtol=1e-7, atol=1e-12)  # angular momentum fixed in the earth frame


def _measured_order(integrator):
    plant = Plant("full")
    cmd = [520.0, 430.0, 470.0, 500.0, 440.0, 480.0]
    env = ((2.0, -1.0, 0.0), (1.0, 0.5, -2.0), (0.01, -0.02, 0.005))

    def run(dt):
        st = plant.initial_state((0.0, 0.0, -50.0), 0.3, 450.0)
        plant.x(st)[10:13] = [0.5, -0.3, 0.2]
        for _ in range(int(round(0.4 / dt))):
            plant.step(st, cmd, env, dt, integrator)
        return plant.x(st).copy()

    ref = run(0.4 / 6400)
    errs = [np.abs(run(dt) - ref).max() for dt in (0.02, 0.01, 0.005)]
    return [math.log2(a / b) for a, b in zip(errs, errs[1:])]


def test_rk4_converges_at_order_four():
    orders = _measured_order("rk4")
    assert all(3.6 < p < 4.4 for p in orders), orders


def test_rk2_converges_at_order_two():
    orders = _measured_order("rk2")
    assert all(1.7 < p < 2.3 for p in orders), orders


@pytest.mark.parametrize("model", ["full", "paper"])
def test_ground_holds_the_vehicle_and_reports_landed(model):
    plant = Plant(model)
    st = plant.initial_state((0.0, 0.0, -2.0), 0.4, 0.0)
    x = plant.x(st)
    x[5] = 3.0  # falling at 3 m/s, then motors off: hits the ground hard
    landed = False
    for _ in range(2000):
        landed = plant.step(st, [0.0] * 6)
        assert x[2] <= 0.0
        assert np.all(np.isfinite(x))
    k = plant.kin(st)
    assert landed and k.pos_ned_m[2] == 0.0 and k.vel_ned_m_s == (0.0, 0.0, 0.0)
    assert k.euler_rad[2] == pytest.approx(0.4)
    # full thrust lifts it off again
    for _ in range(41):
        landed = plant.step(st, [R.omega_max_rad_s] * 6)
    assert not landed and x[2] < 0.0


def test_motor_lag_is_first_order():
    plant = Plant("full")
    st = plant.initial_state((0.0, 0.0, -100.0), 0.0, 0.0)
    tau = R.time_constant_s
    for _ in range(int(round(tau / 0.0005))):
        plant.step(st, [600.0] * 6, dt=0.0005)
    assert plant.kin(st).omega_rad_s[0] == pytest.approx(600.0 * (1 - math.exp(-1)), rel=1e-6)


def test_paper_model_matches_the_full_model_near_hover():
    """Small angles, no gyroscopics: both models give the same accelerations."""
    full, paper = Plant("full", A, R.replace(inertia_kg_m2=0.0)), Plant("paper")
    w = [470.0, 460.0, 468.0, 462.0, 466.0, 464.0]
    env = ((1.0, 0.0, 0.0), (0.5, 0.2, 0.1), (0.001, 0.002, 0.0005))
    sf = full.initial_state((0, 0, -10), 0.2, 0.0)
    full.x(sf)[13:] = w
    sp = paper.initial_state((0, 0, -10), 0.2, 0.0)
    df, dp = full.derivative(sf, w, env), paper.derivative(sp, w, env)
    assert np.allclose(df[3:6], dp[3:6], rtol=1e-12)
    # body angular acceleration at rest about yaw 0.2: paper uses earth-axis moments directly
    assert dp[9:12] == pytest.approx(df[10:13], rel=0.25)


@pytest.mark.parametrize("frame", [(1, 1), (2, 1), (3, 0)])
def test_every_frame_of_the_table_hovers_at_its_trim(frame):
    """The rotor count and geometry come from the frame table alone."""
    a = A.replace(frame_class=frame[0], frame_type=frame[1])
    plant = Plant("full", a)
    n = len(a.motors)
    wh = hover_speed_rad_s(a, n)
    st = plant.initial_state((0.0, 0.0, -10.0), 0.3, wh)
    for _ in range(2000):
        plant.step(st, [wh] * n)
    k = plant.kin(st)
    assert len(k.omega_rad_s) == n
    assert np.allclose(k.pos_ned_m, (0.0, 0.0, -10.0), atol=1e-6)
    assert np.allclose(k.euler_rad, (0.0, 0.0, 0.3), atol=1e-9)
