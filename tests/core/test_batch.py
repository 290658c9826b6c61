"""A batch of vehicles: vehicle k flies exactly the trajectory it flies alone."""

import doctest

import numpy as np
import pytest

import mavhexa.core.batch
from mavhexa.core.batch import Batch
from mavhexa.core.flight import layout as L
from mavhexa.core.model.environment import Environment
from mavhexa.core.params import Config
from mavhexa.core.vehicle import Setpoint, Vehicle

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
    assert doctest.testmod(mavhexa.core.batch).failed == 0


def _mismatch_flight(feedforward: str, truth_scale: float, seconds: float = 20.0):
    """Hover at 10 m in calm air with the true mass and inertia ``truth_scale`` times what the
    controller assumes; the altitude error over the last 5 s (m, RMS)."""
    cfg = Config.from_dict({"smc": {"feedforward": feedforward}})
    a = cfg.airframe
    truth = cfg.replace(airframe=a.replace(mass_kg=a.mass_kg * truth_scale, ixx_kg_m2=a.ixx_kg_m2 * truth_scale,
                                           iyy_kg_m2=a.iyy_kg_m2 * truth_scale,
                                           izz_kg_m2=a.izz_kg_m2 * truth_scale))
    batch = Batch([cfg], seeds=[0], pos_ned_m=[(0.0, 0.0, -10.0)], hovering=True, truths=[truth])
    batch.set_setpoints(pos_ned_m=[(0.0, 0.0, -10.0)])
    errs = []
    for i in range(int(seconds * 100)):
        batch.step(4)
        if i >= (seconds - 5.0) * 100:
            errs.append(batch.pos_ned_m[0, 2] + 10.0)
    return float(np.sqrt(np.mean(np.square(errs)))), batch


def test_a_model_error_is_the_plant_s_alone_and_the_observer_absorbs_it():
    """The truth changes the plant, not the controller's model: 20 % more mass and inertia than
    assumed still hovers with the disturbance observer, and only the truth's constants differ."""
    err_obs, batch = _mismatch_flight("estimated", 1.2)
    err_none, _ = _mismatch_flight("none", 1.2)
    assert err_obs < 0.02 and err_obs < err_none
    exact, plain = Batch([Config()], truths=[None]), Batch([Config()], truths=[Config()])
    assert np.array_equal(exact.vehicles[0].c, plain.vehicles[0].c)  # no truth, or the config: the same
    c = batch.vehicles[0].c
    assert c[L.C_MASS] == Config().airframe.mass_kg  # the controller's model is the config's
    assert c[L.C_INV_M] == pytest.approx(1.0 / (1.2 * Config().airframe.mass_kg))
    with pytest.raises(ValueError, match="frame"):
        Batch([Config()], truths=[Config.from_dict({"airframe": {"frame_type": 1}})])


def _recorded_flight(ticks: int = 1200):
    """Two vehicles of WINDY with their statistics on (held in the second half), and every
    tick's position, yaw, commands, shaped reference and saturation flag recorded."""
    b = Batch([CONFIGS[1], CONFIGS[3]], seeds=[2, 7], pos_ned_m=[START[1], START[3]],
              hovering=True)
    t = np.array([TARGETS[1], TARGETS[3]])
    b.set_setpoints(t[:, :3], t[:, 3])
    b.start_stats(0.3, 0.2, 0.5)
    rec = {k: [] for k in ("pos", "yaw", "cmd", "ref", "sat", "ground", "held")}
    for i in range(ticks):
        b.hold(i >= ticks // 2)
        b.step(1)
        st = b.st
        rec["pos"].append(b.pos_ned_m.copy())
        rec["yaw"].append(b.euler_rad[:, 2].copy())
        rec["cmd"].append(st[:, L.S_CMD:L.S_CMD + 6].copy())
        rec["ref"].append(st[:, [L.S_SHAPER, L.S_SHAPER + 3, L.S_SHAPER + 6]].copy())
        rec["sat"].append(st[:, L.F_SATURATED] != 0.0)
        rec["ground"].append(st[:, L.F_GROUND] != 0.0)
        rec["held"].append(i >= ticks // 2)
    return b, t, {k: np.array(v) for k, v in rec.items()}


def test_the_flight_statistics_are_what_the_recorded_flight_says():
    b, t, r = _recorded_flight()
    s = b.stats()
    h = r["held"]
    alt = (-r["pos"][h, :, 2]) - (-t[:, 2])
    yaw = np.degrees(np.angle(np.exp(1j * (r["yaw"][h] - t[:, 3]))))
    horiz = np.hypot(r["pos"][h, :, 0] - t[:, 0], r["pos"][h, :, 1] - t[:, 1])
    close = dict(rel=1e-12, abs=1e-15)
    assert s.ticks.tolist() == [1200, 1200] and s.held.tolist() == [600, 600]
    assert s.alt_rms_m == pytest.approx(np.sqrt(np.mean(alt ** 2, axis=0)), **close)
    assert s.yaw_rms_deg == pytest.approx(np.sqrt(np.mean(yaw ** 2, axis=0)), **close)
    assert s.horiz_rms_m == pytest.approx(np.sqrt(np.mean(horiz ** 2, axis=0)), **close)
    assert s.alt_peak_m == pytest.approx(np.abs(alt).max(axis=0), **close)
    assert s.horiz_peak_m == pytest.approx(horiz.max(axis=0), **close)
    assert s.cmd_variation_rad_s == pytest.approx(np.abs(np.diff(r["cmd"], axis=0)).sum(axis=(0, 2)), **close)
    assert s.saturated_frac == pytest.approx(r["sat"].mean(axis=0), **close)
    # loss of control as the thresholds say (0.3 m off the reference for 0.2 s, here), per vehicle
    off = np.linalg.norm(r["ref"] - r["pos"], axis=2) > 0.3
    run = np.zeros(2)
    lost = np.zeros(2, bool)
    for row in off:
        run = np.where(row, run + 1, 0)
        lost |= run >= 0.2 * 400 - 1e-9
    assert s.lost_control.tolist() == lost.tolist() and not s.crashed.any()


def test_statistics_leave_the_flight_alone():
    """With the statistics on, every other part of the state has the same bits as without."""
    b, _, _ = _recorded_flight(400)
    plain = Batch([CONFIGS[1], CONFIGS[3]], seeds=[2, 7], pos_ned_m=[START[1], START[3]],
                  hovering=True)
    t = np.array([TARGETS[1], TARGETS[3]])
    plain.set_setpoints(t[:, :3], t[:, 3])
    plain.step(400)
    rest = np.r_[0:L.S_STATS, L.S_STATS + L.ST_SIZE:L.S_SIZE]
    assert np.array_equal(b.st[:, rest], plain.st[:, rest])


def test_a_vehicle_pushed_into_the_ground_is_a_crash_and_a_loss_of_control():
    slam = {"disturbances": [{"kind": "step", "vector_ned": [0.0, 0.0, 60.0], "t0_s": 0.5}]}
    b = Batch([Config(), Config.from_dict({"environment": slam})], pos_ned_m=[(0.0, 0.0, -10.0)] * 2,
              hovering=True)
    b.set_setpoints(pos_ned_m=[(0.0, 0.0, -10.0)] * 2)
    b.start_stats(5.0, 0.5, 2.0)  # the autopilot's thresholds
    b.step(8 * 400)
    s = b.stats()
    assert s.lost_control.tolist() == [False, True] and s.crashed.tolist() == [False, True]
    assert b.nan_rejects.tolist() == [0, 0]


def test_a_centre_of_gravity_offset_is_the_plants_and_the_observer_holds_it():
    """The true centre of gravity 2 cm ahead and 1 cm right of the rotors' centre: the rotors'
    levers change in the plant's rotor block alone (the controller, its observers included,
    keeps the model's), and the hover holds, the observer taking the weight's new moment."""
    cfg = Config.from_dict({"smc": {"feedforward": "estimated"}})
    truth = cfg.replace(airframe=cfg.airframe.replace(cg_x_m=0.02, cg_y_m=0.01))
    b = Batch([cfg, cfg], pos_ned_m=[(0.0, 0.0, -10.0)] * 2, hovering=True, truths=[None, truth])
    b.set_setpoints(pos_ned_m=[(0.0, 0.0, -10.0)] * 2)
    b.step(400 * 10)
    exact, shifted = b.vehicles[0].c, b.vehicles[1].c
    differ = set(np.flatnonzero(exact != shifted).tolist())
    assert differ and differ <= set(range(L.C_ROTORS, L.C_ROTORS + L.R_SIZE))
    assert np.array_equal(exact[L.C_M_ROTORS:L.C_M_ROTORS + L.R_SIZE],
                          shifted[L.C_M_ROTORS:L.C_M_ROTORS + L.R_SIZE])
    err = np.abs(b.pos_ned_m - np.array([0.0, 0.0, -10.0]))
    assert np.all(err < 0.05), err
