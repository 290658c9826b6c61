"""The tree every parameter names: the flight core's Config and the autopilot's own settings."""

from __future__ import annotations

from dataclasses import dataclass, field

from mavhexa.core.autopilot.battery import BatteryParams
from mavhexa.core.autopilot.ekf import EkfParams
from mavhexa.core.autopilot.failsafe import FailsafeParams
from mavhexa.core.autopilot.modes import NavParams
from mavhexa.core.model.motors import MAX_ROTORS
from mavhexa.core.params import Config, Params, Sensors, spec


def vehicle_config() -> Config:
    """The MAVLink vehicle's flight configuration by default: :class:`Config`'s, flying on
    its estimate (AHRS_EKF_TYPE 3) as ArduPilot does, where the library's Config flies on the
    truth as the paper does."""
    return Config(sensors=Sensors(navigation="estimate"))


@dataclass(frozen=True)
class SimFaults(Params):
    """Injected faults."""

    engine_fail_mask: int = spec(0, 0, 2 ** MAX_ROTORS - 1,
                                 doc="bit i stops motor i+1 (bits beyond the frame's motors: none)")
    fail_reallocate: int = spec(1, 0, 1, doc="1: the mixer knows about failed rotors")


@dataclass(frozen=True)
class AutopilotSettings(Params):
    """The autopilot's settings beside the flight core's Config ([autopilot] in a TOML file)."""

    nav: NavParams = field(default_factory=NavParams)
    failsafe: FailsafeParams = field(default_factory=FailsafeParams)
    battery: BatteryParams = field(default_factory=BatteryParams)
    ekf: EkfParams = field(default_factory=EkfParams)
    faults: SimFaults = field(default_factory=SimFaults)


@dataclass(frozen=True)
class Tree:
    """Everything a parameter can name."""

    config: Config = field(default_factory=vehicle_config)
    settings: AutopilotSettings = field(default_factory=AutopilotSettings)
