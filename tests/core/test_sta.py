"""The super-twisting law: finite-time convergence along trajectories, disturbance rejection
without an observer, a continuous command."""

import numpy as np
import pytest

from mavhexa.core.flight.layout import S_LAW
from mavhexa.core.model.environment import Environment
from mavhexa.core.params import Config
from mavhexa.core.vehicle import Setpoint, Vehicle
from tests.conftest import fly

AXES = ("x", "y", "z", "roll", "pitch", "yaw")
HOVER = Setpoint((0.0, 0.0, -10.0), 0.0)
STRONG = {"x": {"k1": 2.0, "k2": 2.0}, "y": {"k1": 2.0, "k2": 2.0}, "z": {"k1": 3.0, "k2": 4.4},
          "yaw": {"k1": 3.0, "k2": 4.4}}  # k1 = 1.5 sqrt(L), k2 = 1.1 L for L = 4


def sta_config(gains=None, **sections) -> Config:
    smc = {**sections.pop("smc", {}),
           **{a: {"law": "sta", **(gains or {}).get(a, {})} for a in AXES}}
    return Config.from_dict({"smc": smc, **sections})


def kicked(cfg: Config, seconds: float):
    """Hover, then a kick in velocity and rate; per tick: the surfaces and the STA integrals."""
    v = Vehicle(cfg, (0.0, 0.0, -10.0), 0.0, hovering=True)
    env = Environment(cfg.environment, np.random.default_rng(3))
    fly(v, env, 0.5, HOVER)
    rates = 9 if cfg.sim.model == "paper" else 10
    v.x[3:6] = [2.5, -2.0, 1.5]
    v.x[rates:rates + 3] = [3.0, -3.0, 1.5]
    v.update_kinematics()
    surfaces, integrals = [], []
    for _ in range(int(seconds * cfg.sim.rate_hz)):
        v.step(1.0 / cfg.sim.rate_hz, HOVER, env)
        surfaces.append(v.signals().control.surfaces)
        integrals.append(v.st[S_LAW:S_LAW + 6].copy())
    t = np.arange(1, len(surfaces) + 1) / cfg.sim.rate_hz
    return t, np.array(surfaces), np.array(integrals)


@pytest.mark.parametrize("axis", [2, 5])
def test_the_lyapunov_function_falls_to_zero_in_finite_time(axis):
    """Moreno and Osorio's V = z^T P z, z = (|S|^1/2 sign S, nu), P = 1/2 [[4 k2 + k1^2, -k1],
    [-k1, 2]], along the trajectory of a directly actuated axis (paper model, true disturbance
    fed forward, so nu = -v exactly): it decreases at every tick until it is 1e-3 of its start,
    reaches 1e-4 of it within 1.5 s, and stays there (the sampling floor)."""
    cfg = sta_config(STRONG, sim={"model": "paper"}, smc={"feedforward": "oracle"})
    t, s, v = kicked(cfg, 4.0)
    g = getattr(cfg.smc, AXES[axis])
    z1, nu = np.sqrt(np.abs(s[:, axis])) * np.sign(s[:, axis]), -v[:, axis]
    lyap = 0.5 * ((4 * g.k2 + g.k1 ** 2) * z1 ** 2 - 2 * g.k1 * z1 * nu + 2 * nu ** 2)
    above = lyap[:-1] > 1e-3 * lyap[0]
    assert above.sum() > 100, "the kick must move the surface"
    assert np.all(np.diff(lyap)[above] < 0.0)
    reached = t[np.argmax(lyap < 1e-4 * lyap[0])]
    assert 0.0 < reached < 1.5
    assert np.all(lyap[t > reached + 0.5] < 1e-3 * lyap[0])


@pytest.mark.parametrize("model", ["paper", "full"])
def test_an_unknown_constant_force_is_taken_out_by_the_integral_term(model):
    """4 N down and 2 N north, no feed-forward: the boundary-layer SMC is left with
    e = d phi / (k lam); the super-twisting integrals settle on -F / m (dS/dt = -w - d) and the
    errors go to zero. (With the full model's motor lag the integrals ripple about it.)"""
    env = {"force_ned_n": [2.0, 0.0, 4.0]}
    cfg = sta_config({"z": {"k1": 3.0, "k2": 4.4}}, sim={"model": model},
                     smc={"feedforward": "none"}, environment=env)
    v = Vehicle(cfg, (0.0, 0.0, -10.0), 0.0, hovering=True)
    calm = Environment(cfg.environment, np.random.default_rng(0))
    fly(v, calm, 20.0, HOVER)
    integrals, positions = [], []
    for _ in range(4000):  # the last 10 s
        v.step(1.0 / cfg.sim.rate_hz, HOVER, calm)
        integrals.append(v.st[S_LAW:S_LAW + 3].copy())
        positions.append(v.kin.pos_ned_m)
    mean = np.mean(integrals, axis=0)
    assert mean[0] == pytest.approx(-0.5, abs=0.02) and mean[2] == pytest.approx(-1.0, abs=0.02)
    err = np.abs(np.array(positions) - (0.0, 0.0, -10.0)).max(axis=0)
    assert err[2] < 2e-4 and err[0] < 5e-3


def test_the_command_is_continuous_where_sign_chatters():
    """The same windy flight under sign() and under super-twisting: total variation of the
    motor commands per second."""
    windy = {"wind_speed_m_s": 4.0, "wind_from_rad": 0.8, "turbulence_w20_m_s": 3.0}
    variation = {}
    for name, cfg in (("sign", Config.from_dict({"smc": {"switching": "sign"}, "environment": windy})),
                      ("sta", sta_config(environment=windy))):
        v = Vehicle(cfg, (0.0, 0.0, -10.0), 0.0, hovering=True)
        sig = fly(v, Environment(cfg.environment, np.random.default_rng(1)), 5.0, HOVER, every=1)
        w = np.array([s.omega_cmd_rad_s for s in sig])
        variation[name] = np.abs(np.diff(w, axis=0)).sum() / 5.0
    assert variation["sta"] < variation["sign"] / 20


def test_every_surface_settles_with_the_default_gains():
    """Full model, wind, turbulence and constant disturbances, the observers' estimate fed
    forward: after the kick every surface is back within a tenth of where it was sent."""
    windy = {"wind_speed_m_s": 4.0, "wind_from_rad": 0.8, "turbulence_w20_m_s": 3.0,
             "force_ned_n": [1.5, -1.0, 2.0], "moment_ned_nm": [0.01, -0.01, 0.005]}
    cfg = sta_config(environment=windy)
    t, s, _ = kicked(cfg, 8.0)
    for axis in range(6):
        kick = np.abs(s[:40, axis]).max()
        assert np.abs(s[t > 6.0, axis]).max() < 0.1 * kick, AXES[axis]
