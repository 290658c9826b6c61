"""The whole flight core: take-off, set points, determinism, rotor failure, guards."""

import math

import numpy as np
import pytest

from mavhexa.core.flight.layout import C_INV_TAU
from mavhexa.core.model.environment import Environment
from mavhexa.core.params import Config
from mavhexa.core.vehicle import Setpoint, Vehicle
from tests.conftest import fly

TURBULENT = {"wind_speed_m_s": 5.0, "turbulence_w20_m_s": 4.0,
             "disturbances": [{"kind": "gust", "vector_ned": [0.0, 5.0, 0.0], "t0_s": 3.0}]}


def test_takeoff_steps_and_landing_from_the_ground(calm):
    v = Vehicle(Config())
    assert v.on_ground
    fly(v, calm, 12.0, Setpoint((0.0, 0.0, -10.0), 0.0))
    assert not v.on_ground and v.kin.pos_ned_m[2] == pytest.approx(-10.0, abs=0.01)
    fly(v, calm, 12.0, Setpoint((0.0, 0.0, -15.0), math.radians(90)))
    assert v.kin.pos_ned_m[2] == pytest.approx(-15.0, abs=0.01)
    assert v.kin.euler_rad[2] == pytest.approx(math.pi / 2, abs=1e-3)
    fly(v, calm, 15.0, Setpoint((0.0, 0.0, 0.5), math.radians(90)))  # ask for below ground: lands
    assert v.on_ground and v.kin.pos_ned_m[2] == 0.0


def test_same_seed_same_trajectory_other_seed_differs():
    def run(seed):
        cfg = Config.from_dict({"environment": TURBULENT})
        v = Vehicle(cfg, (0.0, 0.0, -10.0), 0.0, hovering=True)
        env = Environment(cfg.environment, np.random.default_rng(seed))
        return [s.kin for s in fly(v, env, 5.0, Setpoint((1.0, 0.0, -10.0), 0.3), every=50)]

    assert run(4) == run(4)
    assert run(4) != run(5)


@pytest.mark.parametrize("rotor", range(6))
def test_hover_with_one_rotor_failed_stays_controlled(rotor, calm):
    cfg = Config()
    v = Vehicle(cfg, (0.0, 0.0, -10.0), 0.0, hovering=True)
    sp = Setpoint((0.0, 0.0, -10.0), 0.0)
    fly(v, calm, 1.0, sp)
    v.fail_rotors([rotor])
    sig = fly(v, calm, 10.0, sp, every=40)
    for s in sig:
        assert s.omega_cmd_rad_s[rotor] == 0.0
        assert math.dist(s.kin.pos_ned_m, (0.0, 0.0, -10.0)) < 1.0
        tilt = math.acos(math.cos(s.kin.euler_rad[0]) * math.cos(s.kin.euler_rad[1]))
        assert tilt < math.radians(15)
    assert math.dist(sig[-1].kin.pos_ned_m, (0.0, 0.0, -10.0)) < 0.2


def test_pid_baseline_flies_the_same_interface():
    cfg = Config.from_dict({"sim": {"controller": "pid"}, "environment": {"force_ned_n": [1.0, 1.0, 2.0]}})
    v = Vehicle(cfg)
    env = Environment(cfg.environment, np.random.default_rng(0))
    fly(v, env, 30.0, Setpoint((2.0, -1.0, -8.0), 1.0))
    assert np.allclose(v.kin.pos_ned_m, (2.0, -1.0, -8.0), atol=0.02)
    assert v.kin.euler_rad[2] == pytest.approx(1.0, abs=0.01)


def test_disarmed_means_motors_off_and_it_falls(calm):
    v = Vehicle(Config(), (0.0, 0.0, -5.0), 0.0, hovering=True)
    fly(v, calm, 0.2, None)
    assert v.signals().omega_cmd_rad_s == (0.0,) * 6 and not v.signals().armed
    fly(v, calm, 3.0, None)
    assert v.on_ground


def test_nan_guard_never_keeps_a_non_finite_state(calm):
    """A step whose new state is not finite is dropped (here: a NaN motor time constant)."""
    v = Vehicle(Config(), (0.0, 0.0, -10.0), 0.0, hovering=True)
    sp = Setpoint((0.0, 0.0, -10.0), 0.0)
    fly(v, calm, 0.1, sp)
    before = v.x.copy()
    good = v.c[C_INV_TAU]
    v.c[C_INV_TAU] = math.nan
    fly(v, calm, 0.01, sp)
    assert v.nan_rejects == 4 and np.array_equal(v.x, before)
    v.c[C_INV_TAU] = good
    fly(v, calm, 1.0, sp)
    assert np.all(np.isfinite(v.x)) and v.nan_rejects == 4


def test_live_parameter_change_keeps_flying(calm):
    cfg = Config()
    v = Vehicle(cfg, (0.0, 0.0, -10.0), 0.0, hovering=True)
    sp = Setpoint((0.0, 0.0, -10.0), 0.0)
    fly(v, calm, 1.0, sp)
    v.set_config(Config.from_dict({"airframe": {"mass_kg": 4.6}, "smc": {"z": {"k": 4.0}}}))
    sig = fly(v, calm, 15.0, sp, every=400)
    assert v.kin.pos_ned_m[2] == pytest.approx(-10.0, abs=1e-3)
    assert sig[-1].control.thrust_n == pytest.approx(4.6 * 9.806, rel=1e-3)
    with pytest.raises(ValueError, match="fixed at start-up"):
        v.set_config(Config.from_dict({"sim": {"model": "paper"}}))


def test_paper_configuration_flies_at_20_hz():
    cfg = Config.from_dict({"sim": {"model": "paper", "integrator": "rk2", "rate_hz": 20.0},
                            "smc": {"switching": "sign", "feedforward": "oracle",
                                    "x": {"k": 0.5}, "y": {"k": 0.5}, "z": {"k": 0.5},
                                    "roll": {"lam": 10.0, "k": 20.0}, "pitch": {"lam": 10.0, "k": 20.0},
                                    "yaw": {"k": 1.0}}})
    v = Vehicle(cfg)
    env = Environment(cfg.environment, np.random.default_rng(0))
    fly(v, env, 20.0, Setpoint((0.0, 0.0, -10.0), 0.5))
    assert v.kin.pos_ned_m[2] == pytest.approx(-10.0, abs=0.1)
    assert v.kin.euler_rad[2] == pytest.approx(0.5, abs=0.05)


@pytest.mark.parametrize("north,east", [(40.0, 40.0), (-30.0, 10.0), (0.0, -35.0)])
def test_a_horizontal_move_is_flown_straight_at_the_speed_limit(calm, north, east):
    """The north and east references move as one: along the line to the target, never faster
    than GDN_SPD_XY (per axis limits would fly a diagonal √2 faster, on a dog-leg)."""
    cfg = Config()
    v = Vehicle(cfg, (0.0, 0.0, -10.0), hovering=True)
    limit = cfg.guidance.speed_xy_max_m_s
    sp = Setpoint((north, east, -10.0))
    top, off_line = 0.0, 0.0
    dist = math.hypot(north, east)
    for _ in range(int(20.0 * cfg.sim.rate_hz)):
        v.step(1.0 / cfg.sim.rate_hz, sp, calm)
        r = v.signals().ref
        top = max(top, math.hypot(r.vel_ned_m_s[0], r.vel_ned_m_s[1]))
        off_line = max(off_line, abs(r.pos_ned_m[0] * east - r.pos_ned_m[1] * north) / dist)
    assert limit * 0.99 < top <= limit * (1 + 1e-9) and off_line < 1e-9
    assert math.dist(v.signals().kin.pos_ned_m, (north, east, -10.0)) < 0.05


@pytest.mark.parametrize("frame", [(1, 0), (1, 1), (2, 1), (3, 0), (3, 1)])
def test_every_frame_of_the_table_takes_off_and_flies_to_a_set_point(frame, calm):
    """The rotor count and geometry come from FRAME_CLASS / FRAME_TYPE alone."""
    cfg = Config.from_dict({"airframe": {"frame_class": frame[0], "frame_type": frame[1]}})
    v = Vehicle(cfg)
    fly(v, calm, 15.0, Setpoint((3.0, -2.0, -8.0), 1.0))
    assert np.allclose(v.kin.pos_ned_m, (3.0, -2.0, -8.0), atol=0.02)
    assert v.kin.euler_rad[2] == pytest.approx(1.0, abs=0.01)
    assert len(v.signals().omega_cmd_rad_s) == len(cfg.airframe.motors)
