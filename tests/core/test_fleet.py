"""A fleet: autopilots whose vehicles step together. Each flies, speaks and fails exactly as it
does ticked alone, through resets, reboots and parameter changes of its own."""

from __future__ import annotations

import doctest

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

import mavhexa.core.fleet
from mavhexa.core.autopilot.autopilot import Autopilot
from mavhexa.core.fleet import Fleet
from tests.autopilot.conftest import Gcs, tree

SECONDS = 6.0
ARM, MODE, TAKEOFF = (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_DO_SET_MODE,
                      mavlink.MAV_CMD_NAV_TAKEOFF)


def autopilots() -> list[Autopilot]:
    return [Autopilot(tree(), sysid=k + 1, seed=10 + k, phase=k,
                      home=(-35.36 + 0.001 * k, 149.16, 584.0)) for k in range(3)]


def script(k: int, i: int, gcs: Gcs) -> None:
    """What the operator of vehicle k does before tick i: all take off; then vehicle 0's wind
    changes (new environment buffers), vehicle 1 is reset (a new vehicle), vehicle 2 reboots."""
    if i == 5:
        gcs.command(MODE, 1, 4)
        gcs.command(ARM, 1)
        gcs.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0 + k)
    elif i == 150 and k == 0:
        gcs.set_params(SIM_WIND_SPD=4.0, SIM_WIND_TURB=2.0)
    elif i == 200 and k == 1:
        gcs.ap.reset()
    elif i == 250 and k == 2:
        gcs.ap.reboot()


def fly(together: bool) -> tuple[list[Autopilot], list[list[bytes]]]:
    aps = autopilots()
    gcss = [Gcs(ap, peer=f"gcs{k}") for k, ap in enumerate(aps)]
    fleet = Fleet(aps) if together else None
    dt = 1.0 / aps[0].tree.config.sim.rate_hz
    heard: list[list[bytes]] = [[] for _ in aps]
    for i in range(int(SECONDS / dt)):
        for k, g in enumerate(gcss):
            script(k, i, g)
        if together:
            for g, out in zip(gcss, fleet.tick(dt)):
                g.session.ticked(dt, out)
        else:
            for g in gcss:
                g.session.tick(dt)
        for k, g in enumerate(gcss):
            heard[k] += [bytes(m.get_msgbuf()) for m in g._receive()]
    return aps, heard


def test_each_autopilot_of_a_fleet_flies_and_speaks_as_it_does_alone():
    fleet_aps, fleet_heard = fly(together=True)
    alone_aps, alone_heard = fly(together=False)
    for k in range(3):
        assert fleet_heard[k] == alone_heard[k], k
        assert np.array_equal(fleet_aps[k].vehicle.st, alone_aps[k].vehicle.st), k
        assert fleet_aps[k].time_s == alone_aps[k].time_s
    assert -fleet_aps[0].position_ned_m()[2] > 2.5  # flew, in the new wind
    assert fleet_aps[1].time_s < SECONDS - 1.0      # reset: its clock started again
    assert not fleet_aps[2].modes.armed and fleet_aps[2].time_s < SECONDS - 2.0  # rebooted


def test_the_docstring_example_runs():
    assert doctest.testmod(mavhexa.core.fleet).failed == 0
