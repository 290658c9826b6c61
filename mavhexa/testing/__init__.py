"""Test mavhexa, or your own MAVLink code against it: fixtures, lockstep simulation, waits.

Installing mavhexa registers the pytest plugin (entry point ``pytest11``), which gives every
test suite the fixtures ``mavhexa_vehicle`` (a real vehicle process on free UDP ports) and
``mavhexa_sim`` (the same vehicle in-process, in lockstep, no sockets). See docs/testing.md.
"""

from mavhexa.testing.lockstep import LockstepSim, LockstepSwarm
from mavhexa.testing.process import VehicleProcess
from mavhexa.testing.waits import altitude_within, assert_holds, vehicle_time_s, wait_message

__all__ = ["LockstepSim", "LockstepSwarm", "VehicleProcess", "assert_holds", "altitude_within", "vehicle_time_s",
           "wait_message"]
