"""The sliding-mode laws: the reaching condition, disturbance rejection, the corrected sign."""

import numpy as np
import pytest

from mavhexa.core.flight.layout import C_GAINS, GAIN_STRIDE
from mavhexa.core.model.environment import Environment
from mavhexa.core.params import Config
from mavhexa.core.vehicle import Setpoint, Vehicle
from tests.conftest import fly

AXES = ("x", "y", "z", "roll", "pitch", "yaw")
WINDY = {"wind_speed_m_s": 4.0, "wind_from_rad": 0.8, "turbulence_w20_m_s": 3.0,
         "force_ned_n": [1.5, -1.0, 2.0], "moment_ned_nm": [0.01, -0.01, 0.005]}


def kicked_flight(model: str, seconds: float = 6.0, feedforward: str = "oracle"):
    """Hover, then a kick in velocity and body rate puts every S outside its boundary layer."""
    cfg = Config.from_dict({"sim": {"model": model}, "smc": {"feedforward": feedforward},
                            "environment": WINDY})
    v = Vehicle(cfg, (0.0, 0.0, -10.0), 0.0, hovering=True)
    env = Environment(cfg.environment, np.random.default_rng(3))
    sp = Setpoint((0.0, 0.0, -10.0), 0.0)
    fly(v, env, 0.5, sp)
    rates = 9 if model == "paper" else 10
    v.x[3:6] = [2.5, -2.0, 1.5]
    v.x[rates:rates + 3] = [3.0, -3.0, 1.5]
    v.update_kinematics()
    t0 = v.time_s
    sig = fly(v, env, seconds, sp, every=1)
    t = np.array([s.time_s for s in sig]) - t0
    surfaces = np.array([s.control.surfaces for s in sig])
    return cfg, t, surfaces


def reaching(cfg, t, surfaces, axis):
    """sign(S) dS/dt at the samples outside the boundary layer, and whether each is outside."""
    gains = getattr(cfg.smc, AXES[axis])
    s = surfaces[:, axis]
    ds = np.diff(s) / np.diff(t)
    outside = np.abs(s[:-1]) > gains.phi
    return np.sign(s[:-1]) * ds, outside, gains


@pytest.mark.parametrize("axis", [2, 3, 4, 5])
def test_reaching_condition_holds_for_the_directly_actuated_laws(axis):
    """Paper model (ideal actuators): S dS/dt <= -eta |S| outside the layer, eta = k / 2."""
    cfg, t, surfaces = kicked_flight("paper")
    rate, outside, gains = reaching(cfg, t, surfaces, axis)
    assert outside.sum() >= 3, "the kick must leave the boundary layer"
    assert np.all(rate[outside] <= -0.5 * gains.k)


@pytest.mark.parametrize("model", ["paper", "full"])
def test_every_surface_is_reached_and_kept(model):
    """All six S enter their boundary layer within 2 s of the kick and stay inside.

    x and y act through the attitude loop (the vehicle is under-actuated), and the full model
    adds a 30 ms motor lag, so there the condition holds once the inner loop has caught up:
    from 0.5 s after the kick on, it holds on every axis.
    """
    cfg, t, surfaces = kicked_flight(model)
    for axis in range(6):
        rate, outside, gains = reaching(cfg, t, surfaces, axis)
        late = t[:-1] > 0.5
        assert np.all(rate[outside & late] <= -0.5 * gains.k), AXES[axis]
        assert np.all(np.abs(surfaces[t > 2.0, axis]) <= gains.phi), AXES[axis]


def test_the_papers_printed_sign_diverges():
    """With -k sign(S) as printed (correction 8 in docs/model.md), S grows: S dS/dt > 0.

    The printed law is the core's sign() law with the z gain negated in the constants buffer.
    """
    cfg = Config.from_dict({"sim": {"model": "paper"},
                            "smc": {"switching": "sign", "feedforward": "oracle"}})
    v = Vehicle(cfg, (0.0, 0.0, -10.0), 0.0, hovering=True)
    k_z = C_GAINS + GAIN_STRIDE * 2 + 1
    v.c[k_z] = -v.c[k_z]
    env = Environment(cfg.environment, np.random.default_rng(0))
    v.x[5] = 0.5  # a small push down
    v.update_kinematics()
    sig = fly(v, env, 1.0, Setpoint((0.0, 0.0, -10.0), 0.0), every=40)
    s_z = [abs(s.control.surfaces[2]) for s in sig]
    assert all(b > a for a, b in zip(s_z, s_z[1:]))  # S dS/dt > 0 throughout
    # dS/dt = +k sign(S): |S| grows at the reaching rate instead of shrinking at it
    grow = (s_z[-1] - s_z[1]) / (sig[-1].time_s - sig[1].time_s)
    assert grow == pytest.approx(cfg.smc.z.k, rel=0.1)


@pytest.mark.parametrize("model", ["full", "paper"])
def test_observer_rejects_an_unknown_constant_force(model):
    """4 N down and 2 N north, unknown to the controller: the observer takes them out.

    Without feed-forward the boundary layer leaves e = d phi / (k lam); with the observer the
    error goes to ~0 and the estimate to F / m.
    """
    env_params = {"force_ned_n": [2.0, 0.0, 4.0]}
    errors = {}
    for ff in ("none", "estimated"):
        cfg = Config.from_dict({"sim": {"model": model}, "smc": {"feedforward": ff},
                                "environment": env_params})
        v = Vehicle(cfg, (0.0, 0.0, -10.0), 0.0, hovering=True)
        env = Environment(cfg.environment, np.random.default_rng(0))
        sig = fly(v, env, 25.0, Setpoint((0.0, 0.0, -10.0), 0.0), every=400)[-1]
        errors[ff] = (sig.kin.pos_ned_m[0], sig.kin.pos_ned_m[2] + 10.0)
        if ff == "estimated":
            est = sig.control.dist_acc_est_ned_m_s2
            assert est[0] == pytest.approx(0.5, abs=5e-3) and est[2] == pytest.approx(1.0, abs=5e-3)
    z = cfg.smc.z
    assert errors["none"][1] == pytest.approx(1.0 * z.phi / (z.k * z.lam), rel=0.05)
    assert abs(errors["estimated"][1]) < 1e-3 and abs(errors["estimated"][0]) < 1e-3


def test_sign_chatters_more_than_the_boundary_layer():
    """The same flight with sign() and with sat(S/phi): total variation of the motor commands."""
    variation = {}
    for mode in ("sign", "sat"):
        cfg = Config.from_dict({"smc": {"switching": mode}, "environment": WINDY})
        v = Vehicle(cfg, (0.0, 0.0, -10.0), 0.0, hovering=True)
        env = Environment(cfg.environment, np.random.default_rng(1))
        sig = fly(v, env, 5.0, Setpoint((0.0, 0.0, -10.0), 0.0), every=1)
        w = np.array([s.omega_cmd_rad_s for s in sig])
        variation[mode] = np.abs(np.diff(w, axis=0)).sum() / 5.0
    assert variation["sign"] > 20 * variation["sat"]


def test_disturbance_truth_is_what_the_observer_estimates_in_hover():
    cfg = Config.from_dict({"environment": {"moment_ned_nm": [0.02, -0.01, 0.005]}})
    v = Vehicle(cfg, (0.0, 0.0, -10.0), 0.0, hovering=True)
    env = Environment(cfg.environment, np.random.default_rng(0))
    sig = fly(v, env, 10.0, Setpoint((0.0, 0.0, -10.0), 0.0), every=400)[-1]
    assert np.allclose(sig.control.dist_ang_est_rad_s2, sig.truth.ang_rad_s2, rtol=0.02, atol=0.02)
    assert np.allclose(sig.kin.euler_rad, 0.0, atol=2e-3)

