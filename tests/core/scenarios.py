"""Flights that exercise every branch of the core, summarised as digests of its buffers.

``python -m tests.core.scenarios`` prints one JSON object, scenario name -> list of SHA-256
digests of the state buffer, flight statistics included (every 50 ticks and at the end). The
same run compiled and as plain Python (``MAVHEXA_JIT=0``) must print the same digests.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

from mavhexa.core.flight import layout as L
from mavhexa.core.flight import stats
from mavhexa.core.model.environment import Environment
from mavhexa.core.params import Config
from mavhexa.core.vehicle import Setpoint, Vehicle

WINDY = {"wind_speed_m_s": 3.0, "wind_from_rad": 0.7, "turbulence_w20_m_s": 3.0,
         "disturbances": [{"kind": "step", "target": "force", "vector_ned": [2.0, -1.5, 1.0],
                           "t0_s": 0.5},
                          {"kind": "sine", "target": "moment", "vector_ned": [0.02, -0.01, 0.01],
                           "t0_s": 1.0, "freq_hz": 0.7},
                          {"kind": "gust", "target": "force", "vector_ned": [0.0, 3.0, -1.0],
                           "t0_s": 2.0, "duration_s": 1.5}],
         "profile": [{"t_s": 0.0}, {"t_s": 3.0, "wind_ned_m_s": [1.0, 0.5, 0.0]}]}
STA = {axis: {"law": "sta"} for axis in ("x", "y", "z", "roll", "pitch", "yaw")}
HOVER = Setpoint((0.0, 0.0, -10.0), 0.0)


def _config(**sections) -> Config:
    return Config.from_dict(sections)


def _scenarios():
    """(name, config, start, ticks, set point at t, events (tick, action))."""
    away = Setpoint((4.0, -3.0, -14.0), 1.0, (0.2, 0.0, 0.0), 0.1)
    retuned = _config(smc={"z": {"k": 5.0}}, guidance={"speed_xy_max_m_s": 2.0},
                      sim={"integrator": "rk2"}, environment=WINDY)
    return [
        ("smc_windy_retuned", _config(environment=WINDY), ((0.0, 0.0, -10.0), 0.0, True), 1600,
         lambda t: away, [(800, lambda v: v.set_config(retuned))]),
        ("paper_rk2_sign_oracle",
         _config(sim={"model": "paper", "integrator": "rk2", "rate_hz": 20.0},
                 smc={"switching": "sign", "feedforward": "oracle"}, environment=WINDY),
         ((0.0, 0.0, -10.0), 0.0, True), 200, lambda t: away if t > 1.0 else HOVER, []),
        ("pid", _config(sim={"controller": "pid"}, environment=WINDY),
         ((0.0, 0.0, 0.0), 0.0, False), 1600,
         lambda t: None if t < 0.2 else away, []),
        ("sta_paper", _config(sim={"model": "paper"}, smc=STA, environment=WINDY),
         ((0.0, 0.0, -10.0), 0.0, True), 1200, lambda t: away, []),
        ("rotor_failed_saturating",
         _config(rotor={"omega_max_rad_s": 560.0}, guidance={"speed_up_max_m_s": 6.0,
                                                            "accel_z_max_m_s2": 8.0}),
         ((0.0, 0.0, -10.0), 0.0, True), 1600, lambda t: Setpoint((1.0, 0.0, -25.0), 3.0),
         [(400, lambda v: v.fail_rotors([2])), (1000, lambda v: v.fail_rotors([2, 5], False))]),
        ("takeoff_land_disarm", _config(),
         ((0.0, 0.0, 0.0), 0.5, False), 2400,
         lambda t: (None if t < 0.3 or t > 5.5 else Setpoint((0.0, 0.0, -3.0), 1.0) if t < 3.0
                    else Setpoint((0.5, 0.0, 1.0), 1.0)), []),
    ]


def digest(buf) -> str:
    return hashlib.sha256(np.asarray(buf, dtype=np.float64).tobytes()).hexdigest()[:16]


def run(name=None) -> dict[str, list[str]]:
    """Fly the scenarios (or the one named); their digests."""
    out = {}
    for title, cfg, (pos, yaw, hovering), ticks, plan, events in _scenarios():
        if name is not None and title != name:
            continue
        v = Vehicle(cfg, pos, yaw, hovering)
        env = Environment(cfg.environment, np.random.default_rng(11))
        dt = 1.0 / cfg.sim.rate_hz
        pending = dict(events)
        stats.start(v.st, 2.0, 0.5, 1.0)  # the flight statistics too, held in the second half
        marks = []
        for i in range(ticks):
            if i in pending:
                pending[i](v)
            v.st[L.S_STATS + L.ST_HOLD] = float(i >= ticks // 2)
            v.step(dt, plan(v.time_s), env)
            if i % 50 == 0:
                marks.append(digest(v.st))
        marks.append(digest(v.st) + digest(env.es))
        out[title] = marks
    return out


if __name__ == "__main__":
    print(json.dumps(run()))
