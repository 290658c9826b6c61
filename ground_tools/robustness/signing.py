"""Signing checks: what a keyed vehicle does with signed, unsigned, badly signed and replayed input.

Each :class:`Check` sends one thing to a fresh in-process vehicle (:class:`LockstepSim`) whose
key is :data:`KEY` and reports whether the vehicle *acted* on it (answered or changed state).
A check passes when the vehicle acted exactly when it should, and counted the refusal in
SYS_STATUS ``errors_count2`` exactly when it should not have.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.link.signing import NEW_STREAM_BEHIND_MAX, timestamp_from_unix
from mavhexa.testing import LockstepSim

KEY = bytes(range(1, 33))
WRONG_KEY = bytes(range(101, 133))
NEW_KEY = bytes(range(201, 233))
T0 = timestamp_from_unix(1.8e9)  # the GCS's clock (signing timestamp units)
m = mavlink


def keyed_sim(key: bytes | None = KEY) -> LockstepSim:
    """A vehicle with ``key`` set (None: signing off); its GCS (``sim.mav``) signs with KEY."""
    sim = LockstepSim()
    sim.autopilot.signing.set_key(key)
    sign(sim.mav, KEY, T0)
    return sim


def sign(mav, key: bytes | None, timestamp: int = T0, link_id: int = 0) -> None:
    """Make the pymavlink sender ``mav`` sign with ``key`` (None: unsigned)."""
    mav.signing.secret_key, mav.signing.sign_outgoing = key, key is not None
    mav.signing.timestamp, mav.signing.link_id = timestamp, link_id


def sender(sim: LockstepSim, key: bytes | None, sysid: int = 254, timestamp: int = T0):
    """Another GCS on the same link: a pymavlink sender whose frames reach ``sim``."""
    mav = mavlink.MAVLink(sim.mav.file, sysid, mavlink.MAV_COMP_ID_MISSIONPLANNER)
    sign(mav, key, timestamp)
    return mav


def acked(sim: LockstepSim, command: int) -> bool:
    """Whether a COMMAND_ACK for ``command`` came back (the vehicle acted on it)."""
    return any(a.command == command for a in sim.drain("COMMAND_ACK"))


def arm(mav) -> None:
    mav.command_long_send(1, 1, m.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)


def _signed_command(sim):
    arm(sim.mav)
    return acked(sim, m.MAV_CMD_COMPONENT_ARM_DISARM) and sim.autopilot.modes.armed


def _unsigned(send: Callable, changed: Callable[[LockstepSim], bool],
              sysid: int = 254) -> Callable[[LockstepSim], bool]:
    """A check: an unsigned sender (system ``sysid``) does ``send(mav)``; acted if ``changed(sim)``."""
    def run(sim):
        send(sender(sim, None, sysid))
        sim.advance(0.1)
        return changed(sim)
    return run


def _wrong_key(sim):
    arm(sender(sim, WRONG_KEY))
    return acked(sim, m.MAV_CMD_COMPONENT_ARM_DISARM)


def _tampered(sim):
    mav = sender(sim, None)
    sign(mav, KEY)
    frame = bytearray(mav.command_long_encode(1, 1, m.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                              1, 0, 0, 0, 0, 0, 0).pack(mav))
    frame[-1] ^= 0x40
    sim.deliver(bytes(frame))
    return acked(sim, m.MAV_CMD_COMPONENT_ARM_DISARM)


def _replayed(sim):
    frame = bytes(sim.mav.command_long_encode(1, 1, m.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                              1, 0, 0, 0, 0, 0, 0).pack(sim.mav))
    sim.deliver(frame)
    assert acked(sim, m.MAV_CMD_COMPONENT_ARM_DISARM)  # the original is fine
    sim.send(sim.mav.command_long_encode(1, 1, m.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0))
    sim.drain()  # disarmed again by a newer frame; now the old "arm" comes back
    sim.deliver(frame)
    return acked(sim, m.MAV_CMD_COMPONENT_ARM_DISARM) or sim.autopilot.modes.armed


def _stale_stream(sim):
    sim.autopilot.signing.advance_clock(T0)
    arm(sender(sim, KEY, timestamp=T0 - 2 * NEW_STREAM_BEHIND_MAX))
    return acked(sim, m.MAV_CMD_COMPONENT_ARM_DISARM)


def _param_read(sim):
    sender(sim, None).param_request_read_send(1, 1, b"SIM_MASS", -1)
    return bool(sim.drain("PARAM_VALUE"))


def _request_message(sim):
    sender(sim, None).command_long_send(1, 1, m.MAV_CMD_REQUEST_MESSAGE, 0,
                                        m.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    return acked(sim, m.MAV_CMD_REQUEST_MESSAGE)


def _heartbeat(sim):
    """It reaches the handler (read-only); only a signed one keeps FS_GCS quiet (tested apart)."""
    before = sim.autopilot.counters["handled"]
    sender(sim, None, 255).heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    return sim.autopilot.counters["handled"] > before


def _strict_param_read(sim):
    sim.autopilot.signing.unsigned_read_only = False
    return _param_read(sim)


def _setup_unsigned(sim):
    sender(sim, None).setup_signing_send(1, 1, list(NEW_KEY), T0)
    return sim.autopilot.signing.key != KEY


def _setup_signed(sim):
    sim.mav.setup_signing_send(1, 1, list(NEW_KEY), T0 + 1000)
    sign(sim.mav, NEW_KEY, T0 + 2000)
    return sim.autopilot.signing.key == NEW_KEY and _signed_command(sim)


def _old_key_after_rotation(sim):
    sim.mav.setup_signing_send(1, 1, list(NEW_KEY), T0 + 1000)
    return _signed_command(sim)  # still signing with KEY


@dataclass(frozen=True)
class Check:
    """One probe: ``run(sim)`` is True when the vehicle acted; ``refused`` is what must happen."""

    name: str
    refused: bool
    run: Callable[[LockstepSim], bool]


def _setpoint(mav):
    mav.set_position_target_local_ned_send(0, 1, 1, m.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                           5, 0, -10, 0, 0, 0, 0, 0, 0, 0, 0)


def _armed(sim):
    """Armed on the ground in LOITER: throttle up would take off."""
    arm(sim.mav)
    sim.drain()
    return sim


def _sticks(send: Callable) -> Callable[[LockstepSim], bool]:
    """A check: unsigned sticks from the GCS's system id (SYSID_MYGCS) with the throttle up, on
    an armed vehicle; acted if it took off."""
    return lambda sim: _unsigned(send, lambda s: s.autopilot.modes.flying, 255)(_armed(sim))


def _guided_airborne(sim):
    """Armed and climbing in GUIDED: state-changing input would show."""
    sim.mav.command_long_send(1, 1, m.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0)
    arm(sim.mav)
    sim.mav.command_long_send(1, 1, m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 5)
    sim.advance(1.0)
    sim.drain()
    return sim


CHECKS: tuple[Check, ...] = (
    Check("signed command", False, _signed_command),
    Check("unsigned command", True, _unsigned(arm, lambda s: s.autopilot.modes.armed)),
    Check("unsigned PARAM_SET", True, _unsigned(
        lambda mav: mav.param_set_send(1, 1, b"SIM_WIND_SPD", 7.0, 9),
        lambda s: s.autopilot.registry.get(s.autopilot.tree, "SIM_WIND_SPD") != 0.0)),
    Check("unsigned SET_MODE", True, _unsigned(
        lambda mav: mav.set_mode_send(1, m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4),
        lambda s: s.autopilot.modes.mode == 4)),
    Check("unsigned set point", True, lambda sim: _unsigned(
        _setpoint, lambda s: s.autopilot.modes.target.pos_ned_m[0] != 0.0)(_guided_airborne(sim))),
    Check("unsigned MANUAL_CONTROL", True, _sticks(
        lambda mav: mav.manual_control_send(1, 0, 0, 900, 0, 0))),
    Check("unsigned RC override", True, _sticks(
        lambda mav: mav.rc_channels_override_send(1, 1, 1500, 1500, 1900, 1500, 0, 0, 0, 0))),
    Check("unsigned mission write", True, _unsigned(
        lambda mav: mav.mission_clear_all_send(1, 1, 0), lambda s: bool(s.drain("MISSION_ACK")))),
    Check("wrong key", True, _wrong_key),
    Check("tampered signature", True, _tampered),
    Check("replayed frame", True, _replayed),
    Check("stale new stream", True, _stale_stream),
    Check("unsigned SETUP_SIGNING", True, _setup_unsigned),
    Check("signed SETUP_SIGNING rotates the key", False, _setup_signed),
    Check("old key after a rotation", True, _old_key_after_rotation),
    Check("unsigned HEARTBEAT passes", False, _heartbeat),
    Check("unsigned PARAM_REQUEST_READ passes", False, _param_read),
    Check("unsigned REQUEST_MESSAGE passes", False, _request_message),
    Check("strict: unsigned PARAM_REQUEST_READ", True, _strict_param_read),
)


def run_check(check: Check, key: bytes | None = KEY) -> dict:
    """One check on a fresh vehicle with ``key``: what happened, and whether that is right."""
    sim = keyed_sim(key)
    before = sim.autopilot.rejects.sys_status_errors()[2]
    acted = check.run(sim)
    counted = sim.autopilot.rejects.sys_status_errors()[2] > before
    ok = acted != check.refused and counted == check.refused
    return {"name": check.name, "refused": not acted, "counted": counted, "ok": ok}


def campaign(full: bool = False) -> dict:
    """Every check; the figures for the JSON report."""
    results = [run_check(c) for c in CHECKS]
    return {"tried": len(results), "refused": sum(r["refused"] for r in results),
            "expected_refused": sum(c.refused for c in CHECKS),
            "failures": [r["name"] for r in results if not r["ok"]], "checks": results}
