"""A simple battery: open-circuit voltage linear in the state of charge, a series resistance,
and a current drawn from the rotors' shaft power through a fixed efficiency.

The battery does not feed back on the plant (a sagging pack does not cut thrust); it drives
BATTERY_STATUS, SYS_STATUS and the battery failsafe.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from mavhexa.core.params import Params, spec


@dataclass(frozen=True)
class BatteryParams(Params):
    """The simulated pack and the monitor's failsafe thresholds (ArduPilot's BATT_*)."""

    capacity_mah: float = spec(5000.0, 100.0, 1e6, unit="mAh")
    cells: int = spec(4, 1, 14, doc="cells in series")
    cell_full_v: float = spec(4.2, 3.0, 4.5, unit="V")
    cell_empty_v: float = spec(3.3, 2.5, 4.0, unit="V")
    resistance_ohm: float = spec(0.02, 0.0, 1.0, unit="ohm", doc="pack series resistance")
    efficiency: float = spec(0.7, 0.1, 1.0, doc="shaft power / electrical power")
    avionics_a: float = spec(0.5, 0.0, 20.0, unit="A", doc="current drawn besides the motors")
    low_volt: float = spec(14.0, 0.0, 100.0, unit="V", doc="low-battery voltage, 0 = off")
    low_mah: float = spec(0.0, 0.0, 1e6, unit="mAh", doc="low-battery remaining capacity, 0 = off")
    crit_volt: float = spec(13.2, 0.0, 100.0, unit="V", doc="critical voltage, 0 = off")
    crit_mah: float = spec(0.0, 0.0, 1e6, unit="mAh", doc="critical remaining capacity, 0 = off")
    low_timer_s: float = spec(10.0, 0.0, 120.0, unit="s", doc="how long a low voltage must last")
    low_action: int = spec(2, 0, 4, doc="0 none, 1 LAND, 2 RTL, 3 RTL, 4 LAND (ArduPilot numbers)")
    crit_action: int = spec(1, 0, 4, doc="as low_action")


class BatteryState(NamedTuple):
    """The pack now (a named tuple: immutable, and cheap to build at every slow-loop step)."""

    voltage_v: float
    current_a: float
    used_mah: float
    energy_j: float
    remaining: float  # state of charge, 0..1
    remaining_mah: float


def shaft_power_w(omega_rad_s, kq_nm_per_rad2_s2: float) -> float:
    """Mechanical power of the rotors, sum kQ w^3 (W)."""
    return kq_nm_per_rad2_s2 * sum(w * w * w for w in omega_rad_s)


class Battery:
    """Integrates the charge drawn; :attr:`state` is the pack after the latest step."""

    def __init__(self, params: BatteryParams) -> None:
        self.params = params
        self.used_mah = 0.0
        self.energy_j = 0.0
        v = params.cells * params.cell_full_v
        self.state = BatteryState(v, params.avionics_a, 0.0, 0.0, 1.0, params.capacity_mah)

    def soc(self) -> float:
        """State of charge, 0..1."""
        return min(max(1.0 - self.used_mah / self.params.capacity_mah, 0.0), 1.0)

    def step(self, dt_s: float, shaft_power: float) -> BatteryState:
        """Draw ``shaft_power`` (W) through the motors for ``dt_s``."""
        p = self.params
        soc = self.soc()
        v_oc = p.cells * (p.cell_empty_v + (p.cell_full_v - p.cell_empty_v) * soc)
        v_prev = max(self.state.voltage_v, 0.5 * v_oc)
        current = shaft_power / p.efficiency / v_prev + p.avionics_a
        voltage = max(v_oc - current * p.resistance_ohm, 0.0)
        self.used_mah += current * dt_s / 3.6
        self.energy_j += voltage * current * dt_s
        self.state = BatteryState(voltage, current, self.used_mah, self.energy_j, self.soc(),
                                  max(p.capacity_mah - self.used_mah, 0.0))
        return self.state
