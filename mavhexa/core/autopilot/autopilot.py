"""The whole MAVLink vehicle, pure: messages in, messages out, simulation time in steps.

:class:`Autopilot` owns the flight core (Vehicle + Environment) and everything around it
(ModeMachine, ParamService, Telemetry, Failsafe, Battery). The runtime calls

- :meth:`Autopilot.connect` when a peer appears (a udpout destination, a new sender),
- :meth:`Autopilot.handle` for every decoded message, with the peer it came from,
- :meth:`Autopilot.tick` once per control period (the vehicle steps every tick; modes,
  battery and failsafes every 1/SLOW_LOOP_HZ, holding the set point in between),

and sends what they return: ``(peer, message)`` pairs, peer None meaning every peer. No
clock and no socket is touched here; :attr:`time_s` is simulation time, advanced only by
:meth:`tick`. Tests drive it directly, message by message.

Nothing a peer sends can stop it: an exception in a handler, in a telemetry encoder or in the
slow loop is caught at one place (:meth:`Autopilot._guarded`), counted by cause
(:attr:`Autopilot.faults`, SYS_STATUS ``errors_count4``) and reported in a rate-limited
STATUSTEXT, and the vehicle flies on. Every STATUSTEXT a message triggers passes the
:class:`~mavhexa.core.autopilot.ratelimit.TextLimiter`.
"""

from __future__ import annotations

import math
import struct
import traceback
from collections import Counter
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from pymavlink.dialects.v20.development import (
    MAVLINK_MSG_ID_CURRENT_MODE as CURRENT_MODE_ID,
)

from mavhexa.core.autopilot import commands
from mavhexa.core.autopilot.battery import Battery, shaft_power_w
from mavhexa.core.autopilot.ekf import POSITION_MODES, EkfCheck, NavHealth, health
from mavhexa.core.autopilot.failsafe import Failsafe
from mavhexa.core.autopilot.geofence import (
    ALT_MAX,
    FENCE_ACTIONS,
    GIVE_UP_M,
    Geofence,
    fence_names,
)
from mavhexa.core.autopilot.missions import Missions
from mavhexa.core.autopilot.modes import (
    ATTITUDE_MODES,
    GuidedRequest,
    Mode,
    ModeMachine,
    RtlStage,
    mode_name,
    prearm_failures,
)
from mavhexa.core.autopilot.params import ParamRegistry, ParamService, Tree
from mavhexa.core.autopilot.ratelimit import TextLimiter, text_shape
from mavhexa.core.autopilot.rc import RcInput
from mavhexa.core.autopilot.rejects import RejectLog
from mavhexa.core.autopilot.setpoints import (
    MaskUnsupported,
    SetpointRefused,
    attitude_request,
    check_distance,
    global_request,
    local_request,
)
from mavhexa.core.autopilot.telemetry import (
    SENSORS,
    STATE_SENSORS,
    Telemetry,
    View,
    banner,
)
from mavhexa.core.frames import geodetic_from_ned
from mavhexa.core.link.signing import Signing, apply_setup_signing
from mavhexa.core.model.environment import Environment
from mavhexa.core.model.motors import frame_name
from mavhexa.core.model.rotors import max_thrust_n
from mavhexa.core.params import Config, Disturbance
from mavhexa.core.vehicle import Setpoint, Vehicle

#: a swarm's telemetry schedules are spread over this much time (the period of a 10 Hz stream)
TELEMETRY_PHASE_SPAN_S = 0.1
Out = tuple[Any, Any]  # (peer or None for all, pymavlink message)
Geo = tuple[float, float, float]

#: ArduPilot SITL's default home (CMAC, Canberra): lat, lon (deg), alt (m AMSL), heading (deg)
DEFAULT_HOME = (-35.363261, 149.165230, 584.0, 0.0)
STATUSTEXT_LEN = 50
FAULT_TRACES_KEPT = 16  # tracebacks of new fault causes kept for the shell to print
REBOOT_S = 2.0          # simulation seconds of silence while the autopilot reboots
#: messages a GCS sends that ask for nothing: not handled, and not worth a "not supported"
QUIET_MESSAGES = frozenset(("SYSTEM_TIME", "RADIO_STATUS", "RADIO", "COMMAND_ACK", "STATUSTEXT",
                            "PING", "ONBOARD_COMPUTER_STATUS", "GPS_RTCM_DATA"))
UNSUPPORTED_TOLD_KEPT = 64  # message types told "not supported"; beyond, no more are told
SLOW_LOOP_HZ = 100.0  # the slow loop (modes, battery, failsafes, fence) runs at about this rate; physics every tick
FTP_NAK, FTP_OPEN_RO = 129, 4
FTP_ERR_UNKNOWN_COMMAND, FTP_ERR_FILE_NOT_FOUND = 7, 10
GPS_HDOP_GOOD = 1.4   # ArduPilot's GPS_HDOP_GOOD (140): a higher HDOP fails the pre-arm checks


class Autopilot:
    """A hexacopter on MAVLink: ``handle`` messages, ``tick`` time, send what they return.

    ``phase``: ticks by which this vehicle's slow loop and telemetry schedule are shifted, so
    that the vehicles of a swarm do not all do that work on the same tick (0: the first tick).
    ``truth``: the airframe and rotors the simulated vehicle really has, where the controller
    assumes the parameters' (a campaign's model error; default: the parameters'). It is kept
    across resets and parameter changes.
    """

    def __init__(self, tree: Tree | None = None, *, home: tuple[float, ...] = DEFAULT_HOME,
                 sysid: int = 1, compid: int = mavlink.MAV_COMP_ID_AUTOPILOT1, seed: int = 0,
                 persist: Callable[[Tree], None] | None = None, phase: int = 0,
                 truth: Config | None = None) -> None:
        self._phase0 = int(phase)
        self._truth = truth
        tree = Tree() if tree is None else tree
        self.tree = tree
        self.sysid, self.compid = sysid, compid
        lat, lon, alt = home[0], home[1], home[2]
        yaw = math.radians(home[3]) if len(home) > 3 else 0.0
        self.origin: Geo = (lat, lon, alt)
        self.home: Geo = self.origin
        self.home_ned_m = (0.0, 0.0, 0.0)
        self._seed = seed
        self._yaw0 = yaw
        self._events: list[tuple[int, str]] = []
        self._pending: list[Out] = []  # messages queued by actions, sent with the next replies
        self.limiter = TextLimiter()  # STATUSTEXTs that messages trigger
        self._cause: tuple[str, Any] | None = None  # the message being handled, for the limiter
        self.faults: Counter[str] = Counter()  # exceptions caught, by cause
        self.fault_traces: list[str] = []  # tracebacks of new causes, for the shell to print
        self.storage_faults: dict[str, str] = {}  # file -> why it cannot be written (from the shell)
        self._trusted: set[Any] = set()  # peers on a link the operator trusts
        self._banner_to: list[Any] = []  # peers (None: all) the next tick sends the banner to
        self._unsupported_told: set[str] = set()  # message types told "not supported" once
        self.param_listeners: list[Callable[[str, float], None]] = []
        self.stored_tree = tree  # the parameter storage: what a reboot loads
        self._persist = persist  # the shell's: writes the storage to the --params file
        self._rebooting_s = 0.0  # > 0 while rebooting: silent, deaf
        self.geofence = Geofence(tree.settings.failsafe)  # a reset keeps its zones
        self.missions = Missions(self)  # the protocol, the mission, fence and rally points; a reset keeps them
        self._start()
        self.registry = ParamRegistry()
        self.params = ParamService(self.registry, lambda: self.tree,
                                   lambda t: self.apply_tree(t, announce=False), self.notify,
                                   self._store, lambda: self.stored_tree)
        self.telemetry = Telemetry(phase_s=self._phase0 / tree.config.sim.rate_hz % TELEMETRY_PHASE_SPAN_S)
        self.counters = {"handled": 0, "wrong_target": 0, "setpoints_refused": 0,
                         "setpoints_ignored": 0, "nan_setpoints": 0}
        self.signing = Signing()  # MAVLink 2 signing (off until a key is set); the codecs share it
        self.rejects = RejectLog()  # input the codecs refused (SYS_STATUS errors_*)
        self._statustext_id = 0
        self._configure(self.tree, None)

    def _start(self) -> None:
        """The flight state at the start (and after :meth:`reset`): on the ground at the origin."""
        tree = self.tree
        self.time_s = 0.0
        self.home, self.home_ned_m = self.origin, (0.0, 0.0, 0.0)
        self.vehicle = Vehicle(tree.config, pos_ned_m=(0.0, 0.0, 0.0), yaw_rad=self._yaw0, truth=self._truth,
                               sensors=True)
        self.env = Environment(tree.config.environment, np.random.default_rng(self._seed))
        self.battery = Battery(tree.settings.battery)
        self.failsafe = Failsafe(tree.settings.failsafe, tree.settings.battery)
        self.ekf_check = EkfCheck(tree.settings.ekf)
        self._health: tuple[float, NavHealth] | None = None  # (time, the estimate's health then)
        # home is set (and HOME_POSITION sent) once the estimate has a position: at boot, with a GPS
        self.home_set = self.nav_health().position
        self.modes = ModeMachine(tree.settings.nav, tree.config, self.home_ned_m, self._yaw0, self.notify)
        self.modes.auto = self.missions.runner
        self.modes.rtl_destination = self.rtl_destination
        self.missions.runner.restart()
        self.geofence.reset()
        self.gcs_last_s: float | None = None
        self.rc = RcInput()
        self._sig, self._sig_at_s = self.vehicle.signals(), 0.0
        self._last_setpoint: Setpoint | None = None
        self._last_bits = b""  # _last_setpoint's block, packed (_setpoint_to_fly)
        self._published = (self.modes.mode, self.modes.armed)
        self._every = max(1, round(tree.config.sim.rate_hz / SLOW_LOOP_HZ))
        self._phase = -1 - self._phase0 % self._every  # the slow loop's first tick: 0 + phase

    # ------------------------------------------------------------------ the runtime's calls

    def connect(self, peer: Any, trusted: bool = False) -> None:
        """A new peer: it gets the banner and the default telemetry from now on. ``trusted``:
        it is on a link the operator trusts (it may set up signing)."""
        self.telemetry.add_peer(peer, self.time_s)
        self._banner_to.append(peer)
        if trusted:
            self._trusted.add(peer)

    def disconnect(self, peer: Any) -> None:
        self.telemetry.remove_peer(peer)
        self.params.forget(peer)
        self._trusted.discard(peer)

    def handle(self, msg: Any, peer: Any) -> list[Out]:
        """React to one decoded message from ``peer``; the replies to send."""
        if peer not in self.telemetry:
            self.connect(peer)
        if self._rebooting_s > 0.0:
            return []
        if msg.get_srcSystem() == self.sysid and msg.get_srcComponent() == self.compid:
            return []  # our own frames, looped back
        if not self._for_me(msg):
            self.counters["wrong_target"] += 1
            return []
        handler = _HANDLERS.get(msg.get_type())
        out: list[Out] | None = []
        if handler is None:
            self._not_supported(msg.get_type())
        else:
            self.counters["handled"] += 1
            name = msg.get_type()
            self._cause = (name, getattr(msg, "command", None))
            try:
                out = self._guarded(f"handling {name}", handler, self, msg, peer)
            finally:
                self._cause = None
        return (out or []) + self._drain()

    def tick(self, dt_s: float) -> list[Out]:
        """Step the vehicle by ``dt_s`` (and, at SLOW_LOOP_HZ, the modes, battery and failsafes);
        the messages now due."""
        if not self.tick_begin(dt_s):
            return []
        self.vehicle.step(dt_s, self.setpoint, self.env)
        return self.tick_end(dt_s)

    @property
    def setpoint(self) -> Setpoint | None:
        """What the vehicle flies to at the next step (None: motors off)."""
        return self._last_setpoint

    def tick_begin(self, dt_s: float) -> bool:
        """The part of a tick before the vehicle steps (the slow loop, when due); whether the
        vehicle steps at all (not while rebooting). :class:`~mavhexa.core.fleet.Fleet` steps
        many vehicles between the two halves."""
        if self._rebooting_s > 0.0:
            self._rebooting_s -= dt_s
            if self._rebooting_s <= 1e-9:
                self._rebooting_s = 0.0
                self._restart("Rebooted: parameters loaded from storage", self.stored_tree, boot=True)
            return False
        self._phase = (self._phase + 1) % self._every
        if self._phase == 0:
            self._guarded("in the slow loop", self._guide, dt_s * self._every)
        return True

    def tick_end(self, dt_s: float) -> list[Out]:
        """The part of a tick after the vehicle stepped by ``dt_s``: the messages now due."""
        self.time_s += dt_s
        out: list[Out] = []
        if self.params.sending:
            out += self._guarded("sending parameters", self.params.drain) or []
        if not self.missions.idle:
            out += self._guarded("in the mission protocol", self.missions.poll) or []
        due = self.telemetry.due(self.time_s)
        if due:
            view = self.view()
            cache: dict[int, list[Any]] = {}
            for peer, ids in due:
                for msg_id in ids:
                    msgs = cache.get(msg_id)
                    if msgs is None:
                        msgs = cache[msg_id] = self._guarded(
                            f"encoding message {msg_id}", self.telemetry.encode, msg_id, view) or []
                    out.extend((peer, m) for m in msgs)
        if self._events or self._pending:
            out.extend(self._drain())
        if self._banner_to:
            out.extend((peer, m) for peer in self._banner_to for m in self.banner_messages())
            self._banner_to.clear()
        return out

    def _not_supported(self, name: str) -> None:
        """A message the vehicle does not handle: said once per type, never silence."""
        if name in QUIET_MESSAGES or name in self._unsupported_told:
            return
        if len(self._unsupported_told) < UNSUPPORTED_TOLD_KEPT:
            self._unsupported_told.add(name)
            self.notify(mavlink.MAV_SEVERITY_INFO, f"{name} is not supported by this vehicle")

    def _guarded(self, where: str, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)``, or None if it raised: the one place where a failure is caught."""
        try:
            return fn(*args)
        except Exception as exc:  # noqa: BLE001 - nothing a peer sends may stop the vehicle
            self.fault(where, exc)
            return None

    def _guide(self, dt_s: float) -> None:
        """The slow loop: modes -> the next set point (NaN-guarded), battery, failsafes."""
        vehicle = self.vehicle  # nav and on_ground: cheaper than a whole signals() record
        nav = vehicle.nav  # the modes fly on what the vehicle believes
        self._last_setpoint = self._setpoint_to_fly(self.modes.step(
            dt_s, self.time_s, nav.pos_ned_m, nav.vel_ned_m_s, nav.euler_rad[2], vehicle.on_ground))
        self.battery.step(dt_s, shaft_power_w(vehicle.kin.omega_rad_s, self._kq))
        self._failsafes()
        state = (self.modes.mode, self.modes.armed)
        if state != self._published:  # announce a mode or arming change at once
            self._published = state
            self.telemetry.expedite(mavlink.MAVLINK_MSG_ID_HEARTBEAT, self.time_s)
            self.telemetry.expedite(CURRENT_MODE_ID, self.time_s)

    def _setpoint_to_fly(self, sp: Setpoint | None) -> Setpoint | None:
        """The modes' set point ``sp``, NaN-guarded: a non-finite one is never handed on (the
        last one stays). One equal bit for bit to the last is the last one, so that the vehicle
        keeps the block it has loaded instead of loading the same again."""
        if sp is None:
            return None
        block = sp.block()
        if not all(map(math.isfinite, block)):
            self.counters["nan_setpoints"] += 1
            return self._last_setpoint
        bits = _SETPOINT_BITS.pack(*block)
        if self._last_setpoint is not None and bits == self._last_bits:
            return self._last_setpoint
        self._last_bits = bits
        return sp

    # ------------------------------------------------------------------ state for others

    @property
    def settings(self):
        """The autopilot's settings in force (AutopilotSettings)."""
        return self.tree.settings

    def run_command(self, cmd: commands.Command) -> commands.Reply:
        """Run a command as a COMMAND_LONG from no peer would run (a mission's DO items)."""
        return commands.dispatch(self, cmd, None)

    def signals(self):
        """The vehicle's Signals after the latest tick."""
        return self.vehicle.signals()

    def position_ned_m(self) -> tuple[float, float, float]:
        """Where the vehicle believes it is (its estimate, or the truth)."""
        return self.vehicle.nav.pos_ned_m

    def yaw_rad(self) -> float:
        return self.vehicle.nav.euler_rad[2]

    def nav_health(self) -> NavHealth:
        """The estimate's health now (:mod:`mavhexa.core.autopilot.ekf`)."""
        if self._health is None or self._health[0] != self.time_s:
            v = self.vehicle
            self._health = (self.time_s, health(v.estimate(), v.sensors().gps_fix, v.flies_on_estimate))
        return self._health[1]

    def geodetic(self, pos_ned_m) -> Geo:
        return geodetic_from_ned(pos_ned_m, self.origin)

    def prearm(self) -> list[str]:
        """Pre-arm check failures now (empty when ready to arm)."""
        s = self.tree.settings
        extra = self.geofence.prearm(self.position_ned_m(), self.home_ned_m)
        if self.geofence.enabled & ALT_MAX and s.nav.rtl_alt_m >= s.failsafe.fence_alt_max_m:
            extra.append("RTL_ALT is above FENCE_ALT_MAX")
        b = s.battery
        if b.low_volt > 0 and b.crit_volt >= b.low_volt:
            extra.append("BATT_CRT_VOLT is not below BATT_LOW_VOLT")
        r = self.tree.config.rotor
        if r.omega_min_rad_s >= r.omega_max_rad_s:
            extra.append("SIM_MOT_WMIN is not below SIM_MOT_WMAX")
        extra += [f"{name.capitalize()} not writable" for name in sorted(self.storage_faults)]
        extra += self._nav_prearm()
        return prearm_failures(self.modes.mode, self.vehicle.on_ground, self.failsafe.healthy(self.time_s),
                               self.tree.config, self.failsafe.battery_level > 0, extra)

    def _nav_prearm(self) -> list[str]:
        """The estimate's and the GPS's pre-arm failures (ArduPilot's texts): none while the
        vehicle flies on the truth."""
        h, sensors, out = self.nav_health(), self.tree.config.sensors, []
        if not self.vehicle.flies_on_estimate:
            return out
        if not h.attitude:
            out.append("AHRS: waiting for the estimate")
        if sensors.gps_enable and not h.gps:
            out.append("GPS 1: Bad fix")
        elif sensors.gps_hdop > GPS_HDOP_GOOD:
            out.append(f"GPS 1: High GPS HDOP {sensors.gps_hdop:.1f} (need {GPS_HDOP_GOOD:.1f})")
        if self.modes.mode in POSITION_MODES and not h.position:
            out.append("Need Position Estimate")
        return out

    def view(self) -> View:
        """A snapshot for the telemetry encoders, of the vehicle as it is now (its Signals
        are read again once the time has moved on: a REQUEST_MESSAGE between telemetry ticks
        gets the current attitude, not the last one streamed)."""
        if self._sig_at_s != self.time_s:
            self._sig, self._sig_at_s = self.vehicle.signals(), self.time_s
        fs, modes = self.failsafe, self.modes
        enabled = SENSORS
        fence_on = bool(self.geofence.enabled)
        if not fence_on:
            enabled &= ~mavlink.MAV_SYS_STATUS_GEOFENCE
        h = self.nav_health()
        sensors = self.tree.config.sensors
        for on, bit in ((sensors.gps_enable, mavlink.MAV_SYS_STATUS_SENSOR_GPS),
                        (sensors.mag_enable, mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG),
                        (sensors.baro_enable, mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE)):
            if not on:
                enabled &= ~bit
        health = SENSORS
        for ok, bit in ((h.gps, mavlink.MAV_SYS_STATUS_SENSOR_GPS),
                        (h.compass and sensors.mag_enable, mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG),
                        (h.height and sensors.baro_enable, mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE),
                        (h.attitude, mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL),
                        (h.attitude and not self.ekf_check.failed, mavlink.MAV_SYS_STATUS_AHRS)):
            if not ok:
                health &= ~bit
        if self.geofence.breached:
            health &= ~mavlink.MAV_SYS_STATUS_GEOFENCE
        if fs.battery_level:
            health &= ~mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
        healthy = fs.healthy(self.time_s)
        if not healthy:
            health &= ~STATE_SENSORS
        if not modes.armed and self.tree.settings.nav.arming_check and self.prearm():
            health &= ~mavlink.MAV_SYS_STATUS_PREARM_CHECK
        if not modes.armed:
            status = mavlink.MAV_STATE_STANDBY
        elif fs.gcs_lost or fs.battery_level == 2:
            status = mavlink.MAV_STATE_CRITICAL
        else:
            status = mavlink.MAV_STATE_ACTIVE
        a, r = self.tree.config.airframe, self.tree.config.rotor
        return View(self.time_s, self._sig, self.vehicle.sensors(), h,
                    sensors.gps_numsats, sensors.gps_hdop, self.sysid, int(modes.mode), modes.armed,
                    modes.landed_state(), status, self.origin, self.home_ned_m, self.home,
                    self.battery.state, fs.battery_level, self.tree.settings.battery.cells,
                    enabled, health, r.omega_max_rad_s, self._thrust_max_n,
                    mission=self.missions.runner.status(),
                    rx_errors=self.rejects.sys_status_errors(sum(self.faults.values())),
                    rc_us=self.rc.pulses_us(self.time_s),
                    state_healthy=healthy, rotors=len(a.motors), home_set=self.home_set,
                    fence=self.geofence.status() if fence_on else None)

    # ------------------------------------------------------------------ actions (commands use these)

    def banner_messages(self) -> list[Any]:
        """The banner as STATUSTEXTs (ArduPilot sends it at boot and on DO_SEND_BANNER)."""
        a = self.tree.config.airframe
        return [mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, t.encode(), 0, 0)
                for t in banner(frame_name(a.frame_class, a.frame_type))]

    def notify(self, severity: int, text: str) -> None:
        """Queue a STATUSTEXT for every peer; while a message is handled, only if the
        limiter lets its cause speak."""
        if self._cause is not None and not self.limiter.allow(
                (self._cause, severity, text_shape(text)), self.time_s):
            return
        self._events.append((severity, text))

    def rejected(self, reason: str, count: int = 1) -> None:
        """Input a shell refused (a ``rejects.GROUPS`` reason): counted, reported now and then."""
        text = self.rejects.add(reason, count, self.time_s)
        if text is not None:
            self.notify(mavlink.MAV_SEVERITY_WARNING, text)

    def fault(self, where: str, exc: BaseException) -> None:
        """An exception caught ``where`` (here, or in a shell's encoder): counted by cause,
        reported in a rate-limited STATUSTEXT; the traceback of a new cause is kept for the
        shell to print."""
        cause = f"{where}: {type(exc).__name__}"
        if cause not in self.faults and len(self.fault_traces) < FAULT_TRACES_KEPT:
            self.fault_traces.append("".join(traceback.format_exception(exc)))
        self.faults[cause] += 1
        if self.limiter.allow(("fault", cause), self.time_s):
            self._events.append((mavlink.MAV_SEVERITY_ERROR, f"Internal error {cause}"))

    def storage_fault(self, name: str, reason: str | None) -> None:
        """The shell could not write ``name`` (the log, the parameter file): ``reason``, or
        None when it can again. Arming is refused meanwhile, as ArduPilot does."""
        if reason is None:
            if self.storage_faults.pop(name, None) is not None:
                self.notify(mavlink.MAV_SEVERITY_NOTICE, f"{name.capitalize()} written again")
        elif name not in self.storage_faults:
            self.storage_faults[name] = reason
            self.notify(mavlink.MAV_SEVERITY_CRITICAL, f"{name.capitalize()} write failed: {reason}")

    def arm(self, force: bool) -> tuple[int, str]:
        failures = self.prearm() if self.tree.settings.nav.arming_check else []
        return self.modes.arm(failures, force)

    def set_mode(self, number: int) -> tuple[int, str]:
        """A mode change a client asked for: as ArduCopter, a mode that needs a position is
        refused while the estimate has none."""
        if number in POSITION_MODES and number != self.modes.mode and not self.nav_health().position:
            return mavlink.MAV_RESULT_FAILED, f"Mode change to {mode_name(number)} failed: requires position"
        return self.modes.set_mode(number)

    def guided(self, req: GuidedRequest) -> tuple[int, str]:
        """Apply a GUIDED target after the distance and fence checks (ArduCopter refuses a
        destination outside an enabled fence)."""
        try:
            check_distance(req, self.home_ned_m, self.tree.settings.nav.max_dist_m)
        except SetpointRefused as exc:
            return mavlink.MAV_RESULT_DENIED, str(exc)
        if any(p is not None for p in req.pos_ned_m) and self.geofence.enabled:
            t = self.modes.target.pos_ned_m
            to = tuple(t[i] if p is None else p for i, p in enumerate(req.pos_ned_m))
            if not self.geofence.allows(to, self.home_ned_m):  # type: ignore[arg-type]
                return mavlink.MAV_RESULT_DENIED, "setpoint refused: outside the fence"
        if not self.modes.guided(req):
            return mavlink.MAV_RESULT_FAILED, "needs GUIDED"
        return mavlink.MAV_RESULT_ACCEPTED, ""

    def set_param(self, name: str, value: float, persist: bool = False) -> tuple[int, str]:
        """Change one parameter (from a command or the dashboard): every peer gets PARAM_VALUE;
        ``persist`` saves it like a PARAM_SET. A reboot-only parameter (FRAME_CLASS) is always
        stored, and applied at the next reboot."""
        try:
            if self.registry.reboot_required(name):
                stored = self.params.store_for_reboot(name, value)
                index = self.registry.index[name]
                self._pending.append((None, self.registry.value_message(stored, index)))
                return mavlink.MAV_RESULT_ACCEPTED, ""
            self.apply_tree(self.registry.set(self.tree, name, value))
        except ValueError as exc:
            return mavlink.MAV_RESULT_DENIED, str(exc)
        if persist and self.params.persist is not None:
            self.params.persist(self.tree, name)
        return mavlink.MAV_RESULT_ACCEPTED, ""

    def _store(self, tree: Tree, name: str) -> None:
        """Keep parameter ``name`` of ``tree`` in the storage, as ArduPilot stores each
        parameter set (other live changes are not stored); and in the shell's file, if any."""
        reg = self.registry
        try:
            self.stored_tree = reg.set(self.stored_tree, name, reg.get(tree, name))
        except ValueError:  # it fits only with the live tree's other values: store them all,
            stored = tree   # but the reboot-only values stored and not yet applied
            for other in reg.reboot_names:
                try:
                    stored = reg.set(stored, other, reg.get(self.stored_tree, other))
                except ValueError:
                    pass
            self.stored_tree = stored
        if reg.reboot_required(name):  # not applied: the listeners hear of it now
            for listener in self.param_listeners:
                listener(name, reg.get(self.stored_tree, name))
        if self._persist is not None:
            self._persist(self.stored_tree)

    def set_home(self, home_ned_m) -> tuple[int, str]:
        """Move home (None: here). The NED origin stays where it is."""
        ned = self.position_ned_m() if home_ned_m is None else tuple(home_ned_m)
        if math.dist(ned, (0.0, 0.0, 0.0)) > self.tree.settings.nav.max_dist_m:
            return mavlink.MAV_RESULT_DENIED, "DO_SET_HOME: farther than GUID_DIST_MAX from the origin"
        self.home_ned_m = ned  # type: ignore[assignment]
        self.home = self.geodetic(ned)
        self.modes.set_home(self.home_ned_m)
        self.missions.home_moved()
        self.telemetry.expedite(mavlink.MAVLINK_MSG_ID_HOME_POSITION, self.time_s)
        self.notify(mavlink.MAV_SEVERITY_INFO, "Home set")
        return mavlink.MAV_RESULT_ACCEPTED, ""

    def apply_tree(self, tree: Tree, announce: bool = True) -> None:
        """Make a changed tree live (ValueError if the flight core refuses it). The listeners
        hear of every changed parameter; ``announce`` also sends each one as PARAM_VALUE."""
        old = self.tree
        if tree.config != old.config:
            self.vehicle.set_config(tree.config)
            if tree.config.environment != old.config.environment:
                self.env.set_params(tree.config.environment)
        self.tree = tree
        self._configure(tree, old)
        self._changed(old, tree, announce)

    def _changed(self, old: Tree, tree: Tree, announce: bool) -> None:
        """Tell the listeners of every parameter that differs (``announce``: every peer too)."""
        before, after = self.registry.values(old), self.registry.values(tree)
        for name, value in after.items():
            if before[name] != value:
                for listener in self.param_listeners:
                    listener(name, value)
                if announce:
                    self._pending.append((None, self.registry.value_message(tree, self.registry.index[name])))

    def reset(self) -> None:
        """Start the flight again: on the ground at the origin, disarmed, time 0, no gusts.
        Parameters and peers stay."""
        self._restart("Simulation reset", self.tree)

    def reboot(self) -> None:
        """Reboot as ArduPilot SITL does: silent for REBOOT_S, then a fresh start (as
        :meth:`reset`) with the stored parameters: those set by PARAM_SET (or the dashboard)
        stay, other changes (DO_CHANGE_SPEED) are gone. The mission and the signing key stay."""
        self._rebooting_s = REBOOT_S
        self._last_setpoint = None

    def _restart(self, text: str, tree: Tree, boot: bool = False) -> None:
        env = tree.config.environment
        if env.disturbances:
            tree = replace(tree, config=replace(tree.config, environment=replace(env, disturbances=())))
        old, self.tree = self.tree, tree
        self._start()  # a new vehicle and environment from the tree (a new frame, after a reboot)
        self._configure(tree, None)
        self._changed(old, tree, announce=False)
        self.telemetry.restart(self.time_s)
        self.notify(mavlink.MAV_SEVERITY_NOTICE, text)
        if boot:  # a reboot: the banner again, as at boot
            self._banner_to.append(None)

    def gust(self, vector_ned_n, duration_s: float) -> None:
        """A 1 - cos force pulse (N, NED) from now (ConfigError if out of range)."""
        env = self.tree.config.environment
        now = self.time_s
        gust = Disturbance(kind="gust", target="force", vector_ned=tuple(vector_ned_n), t0_s=now,
                           duration_s=duration_s)
        live = tuple(d for d in env.disturbances if d.kind != "gust" or d.t0_s + d.duration_s > now)
        self.apply_tree(replace(self.tree, config=replace(
            self.tree.config, environment=replace(env, disturbances=live + (gust,)))))

    # ------------------------------------------------------------------ internals

    def _configure(self, tree: Tree, old: Tree | None) -> None:
        s = tree.settings
        self.modes.config, self.modes.nav = tree.config, s.nav
        self.failsafe.params, self.failsafe.battery_params = s.failsafe, s.battery
        self.ekf_check.params = s.ekf
        self.geofence.params = s.failsafe
        self.battery.params = s.battery
        a = tree.config.airframe
        self._kq = a.kq_nm_per_rad2_s2
        self._thrust_max_n = max_thrust_n(tree.config)
        if old is None or s.faults != old.settings.faults:
            mask, rotors = s.faults.engine_fail_mask, len(tree.config.airframe.motors)
            self.vehicle.fail_rotors([i for i in range(rotors) if mask >> i & 1],  # bits beyond: none
                                     reallocate=bool(s.faults.fail_reallocate))

    def _for_me(self, msg: Any) -> bool:
        system = getattr(msg, "target_system", None)
        if system is None:
            system = getattr(msg, "target", 0) if msg.get_type() == "MANUAL_CONTROL" else 0
        component = getattr(msg, "target_component", 0)
        return system in (0, self.sysid) and component in (0, self.compid)

    def rtl_destination(self, pos_ned_m) -> tuple[float, float, float]:
        """Where RTL goes from ``pos_ned_m``, as ArduCopter's AP_Rally: the nearest rally point
        inside the fence; home if that is farther than RALLY_LIMIT_KM (0: no limit) or, with
        RALLY_INCL_HOME, if home is nearer. Horizontal distances; NED, m."""
        nav, fence, home = self.tree.settings.nav, self.geofence, self.home_ned_m
        points = [p for p in self.missions.rally_points_ned_m() if fence.allows(p, home)]
        if not points:
            return home
        here = (pos_ned_m[0], pos_ned_m[1])
        best = min(points, key=lambda p: math.dist(here, p[:2]))
        d = math.dist(here, best[:2])
        if nav.rally_limit_km > 0.0 and d > nav.rally_limit_km * 1000.0:
            return home
        if nav.rally_incl_home and math.dist(here, home[:2]) <= d:
            return home
        return best

    def _failsafes(self) -> None:
        modes = self.modes
        for req in self.failsafe.check(self.time_s, modes.armed, modes.flying, self.gcs_last_s,
                                       self.battery.state, self.vehicle.nan_rejects,
                                       signals=self.vehicle.signals):
            self.notify(mavlink.MAV_SEVERITY_CRITICAL if req.mode else mavlink.MAV_SEVERITY_WARNING,
                        req.text)
            if req.mode is None or not modes.armed:
                continue
            if not modes.flying or req.disarm:
                modes.disarm(True, "crash" if req.disarm else "failsafe")
            elif modes.mode != Mode.LAND and modes.mode != req.mode:
                modes.set_mode(req.mode)
        self._navigation()
        self._fence()

    def _navigation(self) -> None:
        """Home once the estimate has a position; ArduCopter's EKF failsafe and glitch texts
        (checked at 10 Hz)."""
        if not self.ekf_check.due(self.time_s):
            return
        modes, h = self.modes, self.nav_health()
        if not self.home_set and h.position:
            self.home_set = True
            self.telemetry.expedite(mavlink.MAVLINK_MSG_ID_HOME_POSITION, self.time_s)
        for req in self.ekf_check.check(h, modes.armed, modes.mode):
            self.notify(mavlink.MAV_SEVERITY_CRITICAL, req.text)
            if req.mode is not None and modes.flying and modes.mode != req.mode:
                if modes.set_mode(req.mode)[0] == mavlink.MAV_RESULT_ACCEPTED:
                    self.notify(mavlink.MAV_SEVERITY_CRITICAL,
                                f"EKF Failsafe: changed to {mode_name(req.mode)} Mode")

    def _fence(self) -> None:
        """The fence, while flying: on a fresh breach, FENCE_ACTION (LAND instead, beyond
        GIVE_UP_M), as ArduCopter's fence_check; LAND is never left."""
        modes, fence = self.modes, self.geofence
        modes.rtl_ceiling_m = fence.safe_alt_max_m()
        if not (modes.armed and modes.flying and fence.enabled):
            return
        landing = modes.mode == Mode.LAND or modes.rtl_stage == RtlStage.LAND
        fresh, beyond_m = fence.check(self.time_s, self.position_ned_m(), self.home_ned_m, landing)
        if not fresh:
            return
        action = self.tree.settings.failsafe.fence_action
        mode = Mode.LAND if action and beyond_m > GIVE_UP_M else FENCE_ACTIONS.get(action)
        self.notify(mavlink.MAV_SEVERITY_NOTICE, f"{fence_names(fresh)} breached")  # ArduPilot's words
        if mode is not None and modes.mode != Mode.LAND and modes.mode != mode:
            modes.set_mode(mode)

    def _drain(self) -> list[Out]:
        """Queued messages and STATUSTEXTs (long texts in 50-character chunks)."""
        out, self._pending = self._pending, []
        for severity, text in self._events:
            data = text.encode("ascii", "replace")
            if len(data) <= STATUSTEXT_LEN:
                out.append((None, mavlink.MAVLink_statustext_message(severity, data, 0, 0)))
                continue
            self._statustext_id = self._statustext_id % 65535 + 1
            chunks = [data[i:i + STATUSTEXT_LEN] for i in range(0, len(data), STATUSTEXT_LEN)]
            out.extend((None, mavlink.MAVLink_statustext_message(severity, c, self._statustext_id, n))
                       for n, c in enumerate(chunks))
        self._events.clear()
        return out

    def _ack(self, msg: Any, command: int, result: int) -> Any:
        return mavlink.MAVLink_command_ack_message(command, result, 0, 0, msg.get_srcSystem(),
                                                   msg.get_srcComponent())

    # ------------------------------------------------------------------ message handlers

    def _from_my_gcs(self, msg: Any, peer: Any) -> bool:
        """True if ``msg`` comes from the GCS named by SYSID_MYGCS, and, with a signing key set,
        is signed (or came over a trusted link): only such a GCS keeps the GCS failsafe quiet
        and may use the sticks, as in ArduPilot."""
        if msg.get_srcSystem() != self.tree.settings.failsafe.gcs_sysid:
            return False
        return not self.signing.active or peer in self._trusted or bool(getattr(msg, "_signed", False))

    def _on_heartbeat(self, msg: Any, peer: Any) -> list[Out]:
        if self._from_my_gcs(msg, peer):  # whatever its type, as ArduPilot
            self.gcs_last_s = self.time_s
        return []

    def _on_command(self, msg: Any, peer: Any) -> list[Out]:
        cmd = commands.Command.from_message(msg)
        reply = commands.dispatch(self, cmd, peer)
        if reply.text:
            self.notify(mavlink.MAV_SEVERITY_WARNING if reply.result else mavlink.MAV_SEVERITY_INFO,
                        reply.text)
        return [(peer, self._ack(msg, cmd.command, reply.result))] + [(peer, m) for m in reply.follow]

    def _on_set_mode(self, msg: Any, peer: Any) -> list[Out]:
        if msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            result, text = self.set_mode(msg.custom_mode)
        else:
            result, text = mavlink.MAV_RESULT_DENIED, "SET_MODE: only custom modes"
        if text:
            self.notify(mavlink.MAV_SEVERITY_WARNING, text)
        return [(peer, self._ack(msg, mavlink.MAV_CMD_DO_SET_MODE, result))]

    def _on_setpoint(self, msg: Any, peer: Any) -> list[Out]:
        if self.modes.mode != Mode.GUIDED:
            self.counters["setpoints_ignored"] += 1
            self.notify(mavlink.MAV_SEVERITY_WARNING, "Set point ignored: not in GUIDED")
            return []
        kin = self.vehicle.kin

        def parse():
            if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
                req = local_request(msg, kin.pos_ned_m, kin.euler_rad[2], self.home_ned_m)
            else:
                req = global_request(msg, kin.euler_rad[2], self.origin, self.home, kin.pos_ned_m)
            check_distance(req, self.home_ned_m, self.tree.settings.nav.max_dist_m)
            return req
        return self._take_target(parse, self.modes.guided)

    def _on_attitude_target(self, msg: Any, peer: Any) -> list[Out]:
        if self.modes.mode not in ATTITUDE_MODES:
            self.counters["setpoints_ignored"] += 1
            self.notify(mavlink.MAV_SEVERITY_WARNING,
                        "Attitude target ignored: not in GUIDED or GUIDED_NOGPS")
            return []
        g, nav = self.tree.config.guidance, self.tree.settings.nav
        return self._take_target(
            lambda: attitude_request(msg, g.speed_up_max_m_s, g.speed_down_max_m_s, nav.guid_options),
            self.modes.guided_attitude)

    def _take_target(self, parse: Callable[[], Any], apply: Callable[[Any], Any]) -> list[Out]:
        """Hand on the target ``parse`` reads; a refusal is counted and said, and one the vehicle
        cannot follow (MaskUnsupported) also makes it hold."""
        try:
            req = parse()
        except MaskUnsupported as exc:
            self.counters["setpoints_refused"] += 1
            self.modes.hold_here()
            self.notify(mavlink.MAV_SEVERITY_WARNING, f"{exc}; holding")
            return []
        except SetpointRefused as exc:
            self.counters["setpoints_refused"] += 1
            self.notify(mavlink.MAV_SEVERITY_WARNING, str(exc))
            return []
        apply(req)
        return []

    def _on_param_request_list(self, msg: Any, peer: Any) -> list[Out]:
        self.params.request_list(peer)
        return []

    def _on_param_request_read(self, msg: Any, peer: Any) -> list[Out]:
        return self.params.request_read(msg, peer)

    def _on_param_set(self, msg: Any, peer: Any) -> list[Out]:
        return self.params.set(msg, peer)

    def _on_mission(self, msg: Any, peer: Any) -> list[Out]:
        """The mission protocol (missions.py)."""
        return self.missions.handle(msg, peer)

    def _on_manual_control(self, msg: Any, peer: Any) -> list[Out]:
        if not self._sticks_from_my_gcs(msg, peer):
            return []

        def axis(v: int, centre: float = 0.0, span: float = 1000.0) -> float:
            return 0.0 if v == 32767 else (v - centre) / span
        self.modes.set_sticks(axis(msg.x), axis(msg.y), axis(msg.z, 500.0, 500.0), axis(msg.r))
        self.rc.manual(msg.x, msg.y, msg.z, msg.r, self.time_s, self.tree.settings.nav.stick_timeout_s)
        return []

    def _sticks_from_my_gcs(self, msg: Any, peer: Any) -> bool:
        """Sticks are taken only from SYSID_MYGCS, and count as its heartbeat (ArduPilot)."""
        if not self._from_my_gcs(msg, peer):
            self.notify(mavlink.MAV_SEVERITY_WARNING,
                        f"{msg.get_type()} ignored: system {msg.get_srcSystem()} is not SYSID_MYGCS")
            return False
        self.gcs_last_s = self.time_s
        return True

    def _on_rc_override(self, msg: Any, peer: Any) -> list[Out]:
        if not self._sticks_from_my_gcs(msg, peer):
            return []

        def axis(pwm: int) -> float:
            return 0.0 if pwm in (0, 65535, 65534) else (pwm - 1500) / 500.0
        # ArduCopter: 1 roll, 2 pitch (low = forward), 3 throttle, 4 yaw
        self.modes.set_sticks(-axis(msg.chan2_raw), axis(msg.chan1_raw), axis(msg.chan3_raw),
                              axis(msg.chan4_raw))
        self.rc.override([getattr(msg, f"chan{i}_raw") for i in range(1, 19)], self.time_s,
                         self.tree.settings.nav.stick_timeout_s)
        return []

    def _on_request_data_stream(self, msg: Any, peer: Any) -> list[Out]:
        self.telemetry.request_stream(peer, msg.req_stream_id, msg.req_message_rate,
                                      bool(msg.start_stop), self.time_s)
        return []

    def _on_timesync(self, msg: Any, peer: Any) -> list[Out]:
        if msg.tc1 != 0:
            return []
        return [(peer, mavlink.MAVLink_timesync_message(int(self.time_s * 1e9), msg.ts1))]

    def _on_setup_signing(self, msg: Any, peer: Any) -> list[Out]:
        done, text = apply_setup_signing(self.signing, msg, self.sysid, self.modes.armed,
                                         trusted=peer in self._trusted)
        self.notify(mavlink.MAV_SEVERITY_NOTICE if done else mavlink.MAV_SEVERITY_WARNING, text)
        return []

    def _on_log_request_list(self, msg: Any, peer: Any) -> list[Out]:
        """The log protocol: the vehicle keeps no onboard logs (the tlog is the shell's), so
        the list is empty, answered as ArduPilot answers it: one LOG_ENTRY with num_logs 0."""
        return [(peer, mavlink.MAVLink_log_entry_message(0, 0, 0, 0, 0))]

    def _on_log_request_data(self, msg: Any, peer: Any) -> list[Out]:
        """No log has that id: a LOG_DATA of 0 bytes at the offset asked for (the end)."""
        return [(peer, mavlink.MAVLink_log_data_message(msg.id, msg.ofs, 0, [0] * 90))]

    def _on_ftp(self, msg: Any, peer: Any) -> list[Out]:
        """MAVLink FTP is not implemented: NAK every request (MAVProxy then uses PARAM_*)."""
        req = bytes(msg.payload)
        opcode = req[3] if len(req) > 3 else 0
        if opcode == FTP_NAK:
            return []
        seq = (int.from_bytes(req[0:2], "little") + 1) % 65536
        error = FTP_ERR_FILE_NOT_FOUND if opcode == FTP_OPEN_RO else FTP_ERR_UNKNOWN_COMMAND
        payload = bytearray(251)
        payload[0:2] = seq.to_bytes(2, "little")
        payload[2], payload[3], payload[4], payload[5] = req[2] if len(req) > 2 else 0, FTP_NAK, 1, opcode
        payload[12] = error
        return [(peer, mavlink.MAVLink_file_transfer_protocol_message(
            0, msg.get_srcSystem(), msg.get_srcComponent(), list(payload)))]


#: a set point's core block as bytes: equal bytes fly the same (equal floats may not: -0.0 == 0.0)
_SETPOINT_BITS = struct.Struct(f"{len(Setpoint((0.0, 0.0, 0.0)).block())}d")


_HANDLERS: dict[str, Callable[[Autopilot, Any, Any], list[Out]]] = {
    "HEARTBEAT": Autopilot._on_heartbeat,
    "COMMAND_LONG": Autopilot._on_command,
    "COMMAND_INT": Autopilot._on_command,
    "SET_MODE": Autopilot._on_set_mode,
    "SET_ATTITUDE_TARGET": Autopilot._on_attitude_target,
    "SET_POSITION_TARGET_LOCAL_NED": Autopilot._on_setpoint,
    "SET_POSITION_TARGET_GLOBAL_INT": Autopilot._on_setpoint,
    "PARAM_REQUEST_LIST": Autopilot._on_param_request_list,
    "PARAM_REQUEST_READ": Autopilot._on_param_request_read,
    "PARAM_SET": Autopilot._on_param_set,
    "MISSION_REQUEST_LIST": Autopilot._on_mission,
    "MISSION_COUNT": Autopilot._on_mission,
    "MISSION_CLEAR_ALL": Autopilot._on_mission,
    "MISSION_ITEM": Autopilot._on_mission,
    "MISSION_ITEM_INT": Autopilot._on_mission,
    "MISSION_REQUEST": Autopilot._on_mission,
    "MISSION_REQUEST_INT": Autopilot._on_mission,
    "MISSION_ACK": Autopilot._on_mission,
    "MISSION_SET_CURRENT": Autopilot._on_mission,
    "MANUAL_CONTROL": Autopilot._on_manual_control,
    "RC_CHANNELS_OVERRIDE": Autopilot._on_rc_override,
    "REQUEST_DATA_STREAM": Autopilot._on_request_data_stream,
    "TIMESYNC": Autopilot._on_timesync,
    "FILE_TRANSFER_PROTOCOL": Autopilot._on_ftp,
    "LOG_REQUEST_LIST": Autopilot._on_log_request_list,
    "LOG_REQUEST_DATA": Autopilot._on_log_request_data,
    "LOG_ERASE": lambda ap, msg, peer: [],        # nothing to erase
    "LOG_REQUEST_END": lambda ap, msg, peer: [],  # nothing under way
    "SETUP_SIGNING": Autopilot._on_setup_signing,
}

#: message types the autopilot reacts to (for the docs)
HANDLED_MESSAGES = tuple(sorted(_HANDLERS))
