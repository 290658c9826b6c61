"""The contract every plant and controller of the one core keeps, whatever is chosen: each model,
integrator, controller, law, switching and feed-forward, on each frame of the table, takes off,
holds and steps to a set point; its state stays finite; its records have the shapes the rest of
mavhexa reads (one rotor speed per rotor of the frame, six sliding surfaces, a mix within the
rotor limits)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from mavhexa.core.model.environment import Environment
from mavhexa.core.model.motors import FRAMES
from mavhexa.core.params import Config
from mavhexa.core.vehicle import Setpoint, Vehicle

#: sign() without a boundary layer needs its own gains (docs/results.md: the default gains are
#: the boundary layer's; with them sign() at 400 Hz saturates the yaw and loses the heading)
SIGN_GAINS = {"x": {"k": 0.5}, "y": {"k": 0.5}, "z": {"k": 0.5}, "roll": {"lam": 10.0, "k": 20.0},
              "pitch": {"lam": 10.0, "k": 20.0}, "yaw": {"k": 1.0}}
#: (sim, smc) choices: every value of every choice appears at least once
CHOICES = [
    {"sim": {"model": model, "integrator": integrator, "controller": controller},
     "smc": {"switching": switching, "feedforward": feedforward,
             **(SIGN_GAINS if switching == "sign" else {}),
             **({axis: {"law": law} for axis in ("x", "y", "z", "roll", "pitch", "yaw")} if law else {})}}
    for model, integrator, controller, switching, feedforward, law in (
        ("full", "rk4", "smc", "sat", "estimated", None),
        ("full", "rk2", "smc", "sign", "oracle", None),
        ("paper", "rk4", "smc", "sat", "none", None),
        ("paper", "rk2", "smc", "sat", "estimated", "sta"),
        ("full", "rk4", "smc", "sat", "estimated", "sta"),
        ("full", "rk4", "pid", "sat", "estimated", None),
        ("paper", "rk4", "pid", "sat", "none", None),
    )
]
ALL_VALUES = {"model": {"full", "paper"}, "integrator": {"rk4", "rk2"}, "controller": {"smc", "pid"},
              "switching": {"sat", "sign"}, "feedforward": {"none", "oracle", "estimated"}}


def test_the_choices_cover_every_value():
    seen: dict[str, set] = {k: set() for k in ALL_VALUES}
    for c in CHOICES:
        for k in ("model", "integrator", "controller"):
            seen[k].add(c["sim"][k])
        for k in ("switching", "feedforward"):
            seen[k].add(c["smc"][k])
    assert seen == ALL_VALUES


def _id(case) -> str:
    choice, frame = case
    s, m = choice["sim"], choice["smc"]
    law = "sta" if m.get("x", {}).get("law") == "sta" else "smc"
    return f"{s['model']}-{s['integrator']}-{s['controller']}-{m['switching']}-{m['feedforward']}-{law}-{frame}"


CASES = [(choice, frame) for choice, frame in itertools.product(CHOICES, sorted(FRAMES))
         if choice is CHOICES[0] or frame == (2, 0)]  # every choice on the default frame, every frame on the first


@pytest.mark.parametrize("case", CASES, ids=[_id(c) for c in CASES])
def test_every_plant_and_controller_keeps_the_contract(case):
    choice, (frame_class, frame_type) = case
    config = Config.from_dict({**choice, "airframe": {"frame_class": frame_class, "frame_type": frame_type},
                               "environment": {"wind_speed_m_s": 2.0, "turbulence_w20_m_s": 1.0}})
    rotors = len(config.airframe.motors)
    vehicle = Vehicle(config)
    env = Environment(config.environment, np.random.default_rng(3))
    dt = 1.0 / config.sim.rate_hz
    hold, step = Setpoint((0.0, 0.0, -5.0), 0.0), Setpoint((1.0, 0.0, -5.0), 0.3)
    for i in range(int(16.0 / dt)):
        vehicle.step(dt, hold if i * dt < 10.0 else step, env)
    sig = vehicle.signals()
    assert all(math.isfinite(v) for v in (*sig.kin.pos_ned_m, *sig.kin.vel_ned_m_s, *sig.kin.quat_frd_to_ned))
    assert vehicle.nan_rejects == 0 and not sig.on_ground
    assert len(sig.kin.omega_rad_s) == len(sig.omega_cmd_rad_s) == rotors
    assert sig.control is not None and len(sig.control.surfaces) == 6 and sig.mix is not None
    w = config.rotor
    assert all(w.omega_min_rad_s - 1e-9 <= x <= w.omega_max_rad_s + 1e-9 for x in sig.mix.omega_cmd_rad_s)
    assert math.dist(sig.kin.pos_ned_m, (1.0, 0.0, -5.0)) < 0.5  # took off, held, stepped
    assert abs(math.remainder(sig.kin.euler_rad[2] - 0.3, math.tau)) < 0.1
