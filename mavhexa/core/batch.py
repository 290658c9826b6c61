"""Many independent vehicles stepped by one call: the engine of swarms and campaigns.

Each vehicle has its own configuration, state, environment and noise seed; one
:meth:`Batch.step` advances all of them, in parallel across the cores when numba is there.
Vehicle k of a batch flies exactly the trajectory it flies alone (the same
:func:`~mavhexa.core.flight.tick.tick`, on its own rows)::

    >>> import numpy as np
    >>> from mavhexa.core.batch import Batch
    >>> from mavhexa.core.params import Config
    >>> cfg = Config.from_dict({"environment": {"wind_speed_m_s": 3.0, "turbulence_w20_m_s": 2.0}})
    >>> batch = Batch([cfg] * 4, seeds=[0, 1, 2, 3], pos_ned_m=[(0.0, 0.0, -10.0)] * 4,
    ...               hovering=True)
    >>> batch.set_setpoints(pos_ned_m=[(2.0, 0.0, -10.0)] * 4)
    >>> batch.step(4000)  # 10 s at 400 Hz
    >>> bool(np.all(np.abs(batch.pos_ned_m[:, 0] - 2.0) < 0.3))
    True

:meth:`Batch.start_stats` and :meth:`Batch.hold` reduce each flight, in the compiled loop, to
its errors, its command variation and its loss of control (:meth:`Batch.stats`).

The buffers are public: ``st``, ``c``, ``es``, ``ec`` (one row per vehicle; layouts in
:mod:`mavhexa.core.flight.layout` and :mod:`mavhexa.core.flight.environment`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from mavhexa.core.flight import jit, stats
from mavhexa.core.flight import layout as L
from mavhexa.core.flight.tick import run_batch, run_rows
from mavhexa.core.model.environment import Environment
from mavhexa.core.params import Config
from mavhexa.core.vehicle import Vehicle


#: vehicle-steps in one call below which a batch steps on the calling thread alone: waking
#: numba's other threads costs about 0.1-0.5 ms (more when they have gone to sleep between
#: the paced ticks of a swarm), some 1000 vehicle-steps of work
PARALLEL_MIN_STEPS = 2000


class FlightStats(NamedTuple):
    """What each vehicle's flight statistics add up to since :meth:`Batch.start_stats`
    ((N,) arrays; errors against the set point block, over the ticks held)."""

    ticks: np.ndarray           # ticks counted
    held: np.ndarray            # ticks with the hold flag set
    alt_rms_m: np.ndarray
    yaw_rms_deg: np.ndarray
    horiz_rms_m: np.ndarray
    alt_peak_m: np.ndarray      # the largest |altitude error| held, m
    horiz_peak_m: np.ndarray    # the largest horizontal error held, m
    track_rms_m: np.ndarray     # the distance to the shaped reference, off the ground
    track_peak_m: np.ndarray    # its largest, m
    cmd_variation_rad_s: np.ndarray  # sum over ticks and rotors of |change of omega_cmd|
    saturated_frac: np.ndarray  # the fraction of ticks the mixer saturated
    lost_control: np.ndarray    # bool: off the shaped reference too far for too long
    crashed: np.ndarray         # bool: off the reference and on the ground too long


class Batch:
    """N vehicles, each from its config, start (NED m, rad, hovering or on the ground) and
    environment seed, and optionally its truth (the airframe it really has, where its controller
    assumes its config's: a model error).

    ``dt_s`` defaults to 1 / rate_hz of the first config. Every vehicle starts disarmed;
    :meth:`set_setpoints` arms those it is given.
    """

    def __init__(self, configs: Sequence[Config], seeds: Sequence[int] | None = None,
                 pos_ned_m: Sequence[Sequence[float]] | None = None,
                 yaw_rad: Sequence[float] | None = None,
                 hovering: bool | Sequence[bool] = False,
                 dt_s: float | None = None,
                 truths: Sequence[Config | None] | None = None) -> None:
        n = len(configs)
        seeds = range(n) if seeds is None else seeds
        pos = [(0.0, 0.0, 0.0)] * n if pos_ned_m is None else pos_ned_m
        yaw = [0.0] * n if yaw_rad is None else yaw_rad
        hover = [hovering] * n if isinstance(hovering, bool) else list(hovering)
        if not len(seeds) == len(pos) == len(yaw) == len(hover) == n:
            raise ValueError("configs, seeds, pos_ned_m, yaw_rad and hovering must have one entry "
                             "per vehicle")
        truths = [None] * n if truths is None else list(truths)
        if len(truths) != n:
            raise ValueError("truths must have one entry per vehicle")
        self._begin([Vehicle(cfg, tuple(p), y, h, t)
                     for cfg, p, y, h, t in zip(configs, pos, yaw, hover, truths)],
                    [Environment(cfg.environment, np.random.default_rng(s))
                     for cfg, s in zip(configs, seeds)], dt_s)

    @classmethod
    def of(cls, vehicles: Sequence[Vehicle], envs: Sequence[Environment],
           dt_s: float | None = None) -> Batch:
        """A batch of vehicles (and their environments) that exist already: their buffers
        become the batch's rows, and they go on as they were."""
        if not vehicles or len(vehicles) != len(envs):
            raise ValueError("one environment per vehicle, and at least one vehicle")
        batch = cls.__new__(cls)
        batch._begin(vehicles, envs, dt_s)
        return batch

    def _begin(self, vehicles: Sequence[Vehicle], envs: Sequence[Environment],
               dt_s: float | None) -> None:
        self.dt_s = 1.0 / vehicles[0].config.sim.rate_hz if dt_s is None else float(dt_s)
        self.vehicles, self.envs = list(vehicles), list(envs)
        self.armed = np.zeros(len(self.vehicles))
        self._stack()

    def _stack(self) -> None:
        """Stack the vehicles' buffers as rows, and point each vehicle at its rows (plain
        Python: each vehicle keeps its own buffers)."""
        if jit.HAVE_NUMBA:
            n, width = len(self.vehicles), max(len(e.ec) for e in self.envs)
            self.st = np.stack([v.st for v in self.vehicles])
            self.c = np.stack([v.c for v in self.vehicles])
            self.es = np.stack([np.asarray(e.es) for e in self.envs])
            self.ec = np.zeros((n, width))
            for k, (v, e) in enumerate(zip(self.vehicles, self.envs)):
                self.ec[k, :len(e.ec)] = e.ec
                v.st, v.c, e.es, e.ec = self.st[k], self.c[k], self.es[k], self.ec[k]  # shared
            self._rngs = jit.objects([e.rng for e in self.envs])  # the same generators
        self._held = [(v, v.st, v.c, e, e.es, e.ec) for v, e in zip(self.vehicles, self.envs)]

    def adopt(self, vehicles: Sequence[Vehicle], envs: Sequence[Environment]) -> None:
        """Take the vehicles and environments as they are now: one replaced (a reset), or a
        buffer of one replaced (new environment parameters), is stacked in again."""
        held = self._held
        if len(vehicles) == len(held) and all(
                v is h[0] and v.st is h[1] and v.c is h[2] and e is h[3] and e.es is h[4]
                and e.ec is h[5] for v, e, h in zip(vehicles, envs, held)):
            return
        if len(vehicles) != len(self.vehicles):
            self.armed = np.zeros(len(vehicles))
        self.vehicles, self.envs = list(vehicles), list(envs)
        self._stack()

    def load(self, k: int, setpoint) -> None:
        """Vehicle k flies to ``setpoint`` (a :class:`~mavhexa.core.vehicle.Setpoint`; None:
        motors off) from the next step."""
        self.armed[k] = 1.0 if self.vehicles[k].load(setpoint) else 0.0

    def __len__(self) -> int:
        return len(self.vehicles)

    @property
    def pos_ned_m(self) -> np.ndarray:
        """(N, 3) positions, NED m."""
        return self._rows(L.K_POS, 3)

    @property
    def vel_ned_m_s(self) -> np.ndarray:
        """(N, 3) velocities, NED m/s."""
        return self._rows(L.K_VEL, 3)

    @property
    def euler_rad(self) -> np.ndarray:
        """(N, 3) roll, pitch, yaw, rad."""
        return self._rows(L.K_EUL, 3)

    @property
    def nan_rejects(self) -> np.ndarray:
        """(N,) steps whose new state was not finite and was dropped."""
        return self._rows(L.F_NAN, 1)[:, 0].astype(int)

    @property
    def time_s(self) -> np.ndarray:
        """(N,) simulation times, s."""
        return self._rows(L.F_TIME, 1)[:, 0]

    def _rows(self, at: int, n: int) -> np.ndarray:
        if jit.HAVE_NUMBA:
            return self.st[:, at:at + n]
        return np.array([v.st[at:at + n] for v in self.vehicles])

    def set_setpoints(self, pos_ned_m, yaw_rad=None, vel_ff_ned_m_s=None, yaw_rate_ff_rad_s=None,
                      armed=None) -> None:
        """Set points for every vehicle (arrays with one row each; NED m, rad, m/s, rad/s);
        ``armed`` (default all) says which fly, the others stop their motors."""
        n = len(self)
        sp = np.zeros((n, L.SP_SIZE))
        sp[:, L.SP_POS:L.SP_POS + 3] = pos_ned_m
        sp[:, L.SP_YAW] = 0.0 if yaw_rad is None else yaw_rad
        sp[:, L.SP_VEL_FF:L.SP_VEL_FF + 3] = 0.0 if vel_ff_ned_m_s is None else vel_ff_ned_m_s
        sp[:, L.SP_YAW_RATE_FF] = 0.0 if yaw_rate_ff_rad_s is None else yaw_rate_ff_rad_s
        sp[:, L.SP_THRUST] = -1.0
        self.armed[:] = 1.0 if armed is None else np.asarray(armed, dtype=float)
        for v, row in zip(self.vehicles, sp):
            v.st[L.S_SP:L.S_SP + L.SP_SIZE] = row

    def start_stats(self, lost_m: float, lost_s: float, crash_s: float) -> None:
        """Zero and start every vehicle's flight statistics (:mod:`mavhexa.core.flight.stats`),
        judging loss of control as ``lost_m`` (m) off the shaped reference for ``lost_s`` (s),
        and a crash as that on the ground for ``crash_s`` (s). Nothing is held until
        :meth:`hold`."""
        for v in self.vehicles:
            stats.start(v.st, float(lost_m), float(lost_s), float(crash_s))

    def hold(self, held: bool | Sequence[bool]) -> None:
        """Whether the coming ticks count towards the errors held (all, or one flag each)."""
        flags = [held] * len(self) if isinstance(held, bool) else held
        for v, h in zip(self.vehicles, flags):
            v.st[L.S_STATS + L.ST_HOLD] = 1.0 if h else 0.0

    def stats(self) -> FlightStats:
        """Every vehicle's flight statistics so far."""
        b = np.array(self._rows(L.S_STATS, L.ST_SIZE))
        held = np.maximum(b[:, L.ST_HELD], 1.0)
        ticks = b[:, L.ST_TICKS]
        return FlightStats(
            ticks=ticks, held=b[:, L.ST_HELD],
            alt_rms_m=np.sqrt(b[:, L.ST_SQ_ALT] / held),
            yaw_rms_deg=np.sqrt(b[:, L.ST_SQ_YAW] / held),
            horiz_rms_m=np.sqrt(b[:, L.ST_SQ_HORIZ] / held),
            alt_peak_m=b[:, L.ST_MAX_ALT], horiz_peak_m=b[:, L.ST_MAX_HORIZ],
            track_rms_m=np.sqrt(b[:, L.ST_SQ_TRACK] / np.maximum(b[:, L.ST_AIR], 1.0)),
            track_peak_m=b[:, L.ST_MAX_TRACK],
            cmd_variation_rad_s=b[:, L.ST_CHATTER],
            saturated_frac=b[:, L.ST_SATURATED] / np.maximum(ticks, 1.0),
            lost_control=b[:, L.ST_LOST] != 0.0, crashed=b[:, L.ST_CRASHED] != 0.0)

    def step(self, ticks: int = 1, which: Sequence[bool] | None = None) -> None:
        """Advance every vehicle (or those ``which`` says) by ``ticks`` ticks of ``dt_s``."""
        todo = np.full(len(self), int(ticks), dtype=np.int64)
        if which is not None:
            todo[~np.asarray(which, dtype=bool)] = 0
        if not jit.HAVE_NUMBA:
            for v, e, a, n in zip(self.vehicles, self.envs, self.armed, todo):
                for _ in range(n):
                    v.advance(self.dt_s, bool(a), e)
            return
        # across the cores only when there are two vehicles or more and enough work to share (a
        # batch of one in the parallel loop has a second thread that only waits, spinning)
        parallel = len(self) > 1 and todo.sum() >= PARALLEL_MIN_STEPS
        (run_batch if parallel else run_rows)(self.st, self.c, self.es, self.ec, self._rngs,
                                              self.dt_s, self.armed, todo)
