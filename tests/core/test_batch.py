"""A batch of vehicles: vehicle k flies exactly the trajectory it flies alone."""

import doctest

import numpy as np
import pytest

import mavhexa.batch
from mavhexa.batch import Batch
from mavhexa.model.environment import Environment
from mavhexa.params import Config
from mavhexa.vehicle import Setpoint, Vehicle

WINDY = {"wind_speed_m_s": 4.0, "wind_from_rad": 0.8, "turbulence_w20_m_s": 3.0,
         "disturbances": [{"kind": "gust", "vector_ned": [0.0, 4.0, -1.0], "t0_s": 1.0,
                           "duration_s": 1.5},
                          {"kind": "sine", "target": "moment", "vector_ned": [0.0, 0.0, 0.01],
                           "t0_s": 0.5}]}
CONFIGS = [
    Config(),
    Config.from_dict({"environment": WINDY}),
    Config.from_dict({"sim": {"controller": "pid"}, "environment": {"turbulence_w20_m_s": 2.0}}),
    Config.from_dict({"smc": {a: {"law": "sta"} for a in ("x", "y", "z", "roll", "pitch", "yaw")},
                      "environment": WINDY}),
    Config.from_dict({"airframe": {"frame_class": 1, "frame_type": 1},
                      "environment": {"wind_speed_m_s": 2.0, "turbulence_w20_m_s": 1.0}}),
    Config.from_dict({"sim": {"model": "paper"}, "environment": WINDY}),
]
SEEDS = [3, 1, 4, 1, 5, 9]
START = [(0.0, 0.0, -10.0), (1.0, 2.0, -8.0), (0.0, 0.0, 0.0), (0.0, 0.0, -12.0), (5.0, 0.0, -3.0),
         (0.0, -1.0, -10.0)]
TARGETS = [(2.0, 0.0, -10.0, 0.5), (-3.0, 4.0, -9.0, -1.0), (0.0, 0.0, -5.0, 0.0),
           (3.0, 3.0, -12.0, 2.0), (5.0, 1.0, -4.0, 0.3), (1.0, -1.0, -11.0, 0.2)]
TICKS = 1700  # more than two noise blocks of the turbulent ones


def alone(k: int, ticks: int, fail_at: int | None = None) -> Vehicle:
    cfg = CONFIGS[k]
    v = Vehicle(cfg, START[k], 0.1 * k, hovering=START[k][2] < 0.0)
    env = Environment(cfg.environment, np.random.default_rng(SEEDS[k]))
    sp = Setpoint(TARGETS[k][:3], TARGETS[k][3])
    for i in range(ticks):
        if i == fail_at:
            v.fail_rotors([2])
        v.step(1.0 / 400.0, sp, env)
    return v


def batch(fail_at: int | None = None) -> Batch:
    b = Batch(CONFIGS, seeds=SEEDS, pos_ned_m=START, yaw_rad=[0.1 * k for k in range(len(CONFIGS))],
              hovering=[p[2] < 0.0 for p in START])
    t = np.array(TARGETS)
    b.set_setpoints(t[:, :3], t[:, 3])
    if fail_at is None:
        b.step(TICKS)
    else:
        b.step(fail_at)
        b.vehicles[1].fail_rotors([2])
        b.step(TICKS - fail_at)
    return b


def test_each_vehicle_of_a_batch_flies_as_it_flies_alone():
    b = batch()
    for k in range(len(CONFIGS)):
        v = alone(k, TICKS)
        assert np.array_equal(b.vehicles[k].st, v.st), k
        assert b.vehicles[k].signals().kin == v.signals().kin
    assert np.all(np.abs(b.pos_ned_m - np.array(TARGETS)[:, :3]) < 0.6)
    assert np.all(b.time_s == pytest.approx(TICKS / 400.0))


def test_a_change_to_one_vehicle_of_a_batch_is_its_own():
    b = batch(fail_at=600)
    assert np.array_equal(b.vehicles[1].st, alone(1, TICKS, fail_at=600).st)
    assert np.array_equal(b.vehicles[0].st, alone(0, TICKS).st)
    assert b.vehicles[1].signals().omega_cmd_rad_s[2] == 0.0


def test_a_batch_of_one_flies_as_the_vehicle_alone():
    b = Batch([CONFIGS[1]], seeds=[SEEDS[1]], pos_ned_m=[START[1]], yaw_rad=[0.1], hovering=True)
    b.set_setpoints([TARGETS[1][:3]], [TARGETS[1][3]])
    b.step(TICKS)
    assert np.array_equal(b.vehicles[0].st, alone(1, TICKS).st)


def test_the_docstring_example_runs():
    assert doctest.testmod(mavhexa.batch).failed == 0
