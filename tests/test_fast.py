"""The compiled tick (mavhexa.fast) against the reference Vehicle, side by side.

Both vehicles get the same set points and the same environment (two Environment instances
with one seed) and must agree to 1e-9 (relative or absolute) in the plant state at every
tick and in every field of signals(). On one machine the kernel is in fact bit-identical
to the reference (it replicates CPython's hypot, pow and sum), so even the chattering
sign() law and the saturating mixer do not make them drift apart over the 10-20 s runs.
"""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba")

from mavhexa import fast  # noqa: E402
from mavhexa.model.environment import EnvSample, Environment  # noqa: E402
from mavhexa.params import Config  # noqa: E402
from mavhexa.vehicle import Setpoint, Vehicle  # noqa: E402

TOL = 1e-9
ROOT = Path(__file__).resolve().parents[1]
HOVER = Setpoint((0.0, 0.0, -10.0), 0.0)
WINDY = {"wind_speed_m_s": 3.0, "wind_from_rad": 0.7, "turbulence_w20_m_s": 3.0,
         "disturbances": [{"kind": "step", "target": "force", "vector_ned": [2.0, -1.5, 1.0],
                           "t0_s": 2.0},
                          {"kind": "step", "target": "moment", "vector_ned": [0.02, -0.01, 0.01],
                           "t0_s": 4.0}]}

pytestmark = pytest.mark.skipif(not fast.HAVE_NUMBA, reason="MAVHEXA_JIT=0: the kernel is not compiled")


def flatten(value, path="signals"):
    """(path, leaf) pairs of a nested record of dataclasses, tuples and scalars."""
    if dataclasses.is_dataclass(value):
        for f in dataclasses.fields(value):
            yield from flatten(getattr(value, f.name), f"{path}.{f.name}")
    elif isinstance(value, tuple):
        for i, v in enumerate(value):
            yield from flatten(v, f"{path}[{i}]")
    else:
        yield path, value


def assert_agree(ref, got, what):
    """Every leaf equal; floats to TOL (relative or absolute)."""
    pairs_ref, pairs_got = list(flatten(ref, what)), list(flatten(got, what))
    assert [p for p, _ in pairs_ref] == [p for p, _ in pairs_got], what
    for (path, a), (_, b) in zip(pairs_ref, pairs_got):
        if isinstance(a, float) and not isinstance(a, bool):
            assert isinstance(b, float), path
            assert math.isclose(a, b, rel_tol=TOL, abs_tol=TOL) or (math.isnan(a) and math.isnan(b)), \
                f"{path}: reference {a!r}, fast {b!r}"
        else:
            assert a == b, f"{path}: reference {a!r}, fast {b!r}"


def side_by_side(cfg: Config, seconds: float, setpoint, *, pos=(0.0, 0.0, -10.0), yaw=0.0,
                 hovering=True, seed=7, events=(), every=8, make_env=Environment):
    """Fly the reference and the fast vehicle together; compare each tick.

    Returns both vehicles and how many compared ticks had a saturated mixer.
    """
    ref = Vehicle(cfg, pos, yaw, hovering)
    got = fast.FastVehicle(cfg, pos, yaw, hovering)
    env_ref = make_env(cfg.environment, np.random.default_rng(seed))
    env_got = make_env(cfg.environment, np.random.default_rng(seed))
    assert_agree(ref.signals(), got.signals(), "initial")
    dt = 1.0 / cfg.sim.rate_hz
    pending = sorted(events, key=lambda e: e[0])
    saturated = 0
    for i in range(int(round(seconds / dt))):
        while pending and ref.time_s >= pending[0][0] - 1e-9:
            _, action = pending.pop(0)
            action(ref)
            action(got)
        sp = setpoint(ref.time_s) if callable(setpoint) else setpoint
        ref.step(dt, sp, env_ref)
        got.step(dt, sp, env_got)
        x_ref, x_got = np.array(ref.x), np.array(got.x)
        assert np.allclose(x_ref, x_got, rtol=TOL, atol=TOL), f"state at tick {i}: {x_ref - x_got}"
        assert ref.on_ground == got.on_ground and ref.time_s == got.time_s
        if i % every == 0:
            sig = ref.signals()
            assert_agree(sig, got.signals(), f"tick {i}")
            saturated += sig.mix is not None and sig.mix.saturated
    assert_agree(ref.signals(), got.signals(), "final")
    assert ref.nan_rejects == got.nan_rejects
    return ref, got, saturated


def test_default_config_with_live_parameter_changes():
    cfg = Config()
    retuned = Config.from_dict({"smc": {"z": {"k": 5.0}, "yaw": {"lam": 4.0}},
                                "guidance": {"speed_xy_max_m_s": 2.0},
                                "sim": {"integrator": "rk2"}})
    side_by_side(cfg, 15.0, Setpoint((4.0, -3.0, -14.0), 1.0),
                 events=[(6.0, lambda v: v.set_config(retuned)), (10.0, lambda v: v.set_config(cfg))])


def test_paper_model_rk2_coarse_step_sign_oracle():
    cfg = Config.from_dict({"sim": {"model": "paper", "integrator": "rk2", "rate_hz": 20.0},
                            "smc": {"switching": "sign", "feedforward": "oracle"},
                            "environment": WINDY})
    side_by_side(cfg, 20.0, lambda t: Setpoint((2.0, 1.0, -12.0), 0.8) if t > 1.0 else HOVER, every=1)


def test_no_feedforward():
    cfg = Config.from_dict({"smc": {"feedforward": "none"}})
    side_by_side(cfg, 10.0, Setpoint((-2.0, 3.0, -8.0), -2.5))


@pytest.mark.parametrize("model", ["full", "paper"])
def test_wind_turbulence_step_force_and_moment(model):
    cfg = Config.from_dict({"environment": WINDY, "sim": {"model": model}})
    drift_east = Setpoint((1.0, 1.0, -11.0), 0.3, (0.2, 0.0, 0.0))
    side_by_side(cfg, 12.0, lambda t: drift_east if t > 3.0 else HOVER)


def test_saturating_climb_and_yaw_step_uses_the_python_mixer():
    cfg = Config.from_dict({"rotor": {"omega_max_rad_s": 560.0},
                            "guidance": {"speed_up_max_m_s": 6.0, "accel_z_max_m_s2": 8.0,
                                         "yaw_rate_max_rad_s": 4.0, "yaw_accel_max_rad_s2": 20.0}})
    _, _, saturated = side_by_side(cfg, 12.0, Setpoint((0.0, 0.0, -25.0), 3.0), every=1)
    assert saturated > 20


@pytest.mark.parametrize("reallocate", [True, False])
def test_one_rotor_failed(reallocate):
    cfg = Config.from_dict({"environment": {"wind_speed_m_s": 2.0}})
    side_by_side(cfg, 10.0, Setpoint((1.0, 0.0, -10.0), 0.5), every=4,
                 events=[(2.0, lambda v: v.fail_rotors([2], reallocate=reallocate))])


def test_landed_takeoff_land_disarm():
    def plan(t):
        if t < 1.0 or t > 17.0:
            return None  # disarmed on the ground
        return Setpoint((0.0, 0.0, -5.0), 1.0) if t < 9.0 else Setpoint((0.5, 0.0, 1.0), 1.0)

    ref, got, _ = side_by_side(Config(), 18.0, plan, pos=(0.0, 0.0, 0.0), hovering=False)
    assert got.on_ground and got.signals().control is None


@pytest.mark.parametrize("model", ["full", "paper"])
def test_a_tumbling_airframe_has_its_rates_bounded_the_same_way(model):
    """10 N m about north, twice what the rotors can answer: it tumbles at RATE_MAX_RAD_S."""
    from mavhexa.model.plant import RATE_MAX_RAD_S
    cfg = Config.from_dict({"sim": {"model": model}, "environment": {"moment_ned_nm": [10.0, 0.0, 0.0]}})
    ref, got, _ = side_by_side(cfg, 1.0, HOVER, every=2)  # before it reaches the ground
    rates = got.signals().kin.euler_rate_rad_s if model == "paper" else got.signals().kin.rate_frd_rad_s
    assert RATE_MAX_RAD_S * 0.9 < math.sqrt(sum(r * r for r in rates)) <= RATE_MAX_RAD_S * (1 + 1e-12)
    assert all(map(math.isfinite, got.x)) and got.nan_rejects == 0


class NaNForce(Environment):
    """An environment whose disturbance force is NaN for 10 ms from t = 1 s."""

    def sample(self, t_s, dt_s, pos_ned_m, vel_ned_m_s):
        s = super().sample(t_s, dt_s, pos_ned_m, vel_ned_m_s)
        if 1.0 <= t_s < 1.01:
            return EnvSample(s.wind_ned_m_s, (math.nan, 0.0, 0.0), s.moment_ned_nm)
        return s


def test_nan_guard_drops_the_same_states():
    ref, got, _ = side_by_side(Config(), 3.0, HOVER, every=1, make_env=NaNForce)
    assert got.nan_rejects == ref.nan_rejects == 4


def test_kick_through_the_state_view_and_kin_setter():
    """In-place edits of x and a new kin reach the kernel as they reach the reference."""
    cfg = Config()
    ref, got = (cls(cfg, HOVER.pos_ned_m, 0.0, True) for cls in (Vehicle, fast.FastVehicle))
    for v in (ref, got):
        env = Environment(cfg.environment, np.random.default_rng(1))
        for _ in range(200):
            v.step(0.0025, HOVER, env)
        v.x[3:6] = [2.5, -2.0, 1.5]
        v.x[10:13] = [3.0, -3.0, 1.5]
        v.kin = v.plant.kinematics(list(v.x))
        for _ in range(800):
            v.step(0.0025, HOVER, env)
    assert np.allclose(ref.x, got.x, rtol=TOL, atol=TOL)
    assert_agree(ref.signals(), got.signals(), "after the kick")


def test_pid_runs_the_reference_step():
    cfg = Config.from_dict({"sim": {"controller": "pid"}})
    assert type(fast.make_vehicle(cfg)) is Vehicle
    side_by_side(cfg, 3.0, Setpoint((1.0, 0.0, -11.0), 0.5), every=20)


def test_make_vehicle_picks_the_kernel():
    v = fast.make_vehicle(Config(), pos_ned_m=(0.0, 0.0, -3.0), hovering=True)
    assert isinstance(v, fast.FastVehicle) and v.kin.pos_ned_m == (0.0, 0.0, -3.0)


def test_without_numba_everything_runs_in_python():
    """MAVHEXA_JIT=0: make_vehicle gives the reference, and the kernel itself runs uncompiled."""
    code = """if True:
        import numpy as np
        from mavhexa import fast
        from mavhexa.model.environment import Environment
        from mavhexa.params import Config
        from mavhexa.vehicle import Setpoint, Vehicle
        assert not fast.HAVE_NUMBA and type(fast.make_vehicle(Config())) is Vehicle
        import sys
        assert "numba" not in sys.modules
        cfg = Config.from_dict({"environment": {"wind_speed_m_s": 2.0, "turbulence_w20_m_s": 1.0}})
        a, b = Vehicle(cfg, (0, 0, -10), 0.0, True), fast.FastVehicle(cfg, (0, 0, -10), 0.0, True)
        ea, eb = (Environment(cfg.environment, np.random.default_rng(2)) for _ in range(2))
        for _ in range(100):
            a.step(0.0025, Setpoint((1.0, 0.0, -11.0), 0.5), ea)
            b.step(0.0025, Setpoint((1.0, 0.0, -11.0), 0.5), eb)
        assert np.allclose(a.x, b.x, rtol=1e-9, atol=1e-9), np.array(a.x) - b.x
        print("ok")
    """
    env = {**os.environ, "MAVHEXA_JIT": "0", "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=120, cwd=ROOT)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr

