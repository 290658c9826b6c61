"""RC input as RC_CHANNELS reports it: no radio, so every channel rests where ArduPilot SITL's do,
and a GCS's overrides move them.

- RC_CHANNELS_OVERRIDE sets channels 1..18. Channels 1..8: UINT16_MAX ignores the field, 0
  releases the channel; channels 9..18: 0 or UINT16_MAX ignores it, UINT16_MAX - 1 releases it
  (the MAVLink definition).
- MANUAL_CONTROL is shown on channels 1..4 as ArduPilot maps it: roll from ``y``, pitch from
  ``x`` (forward is a low pulse), throttle from ``z`` (0..1000), yaw from ``r``.
- An override lapses after RC_OVERRIDE_TIME (simulation time) without a repeat, as the sticks do.

Pulses are microseconds. This is what the vehicle reports; the sticks it flies come from the
same messages (``ModeMachine.set_sticks``).
"""

from __future__ import annotations

CHANNELS = 18
UINT16_MAX = 65535
#: the resting pulse of each channel (us): throttle (3) low, the rest centred
REST_US = tuple(1000 if ch == 3 else 1500 for ch in range(1, CHANNELS + 1))
PULSE_MIN_US, PULSE_MAX_US = 800, 2200  # pulses outside this are not pulses: ignored


class RcInput:
    """The 18 channels' pulses (us), with per-channel override expiry in simulation time."""

    def __init__(self) -> None:
        self._override: list[int | None] = [None] * CHANNELS
        self._until_s = [0.0] * CHANNELS

    def override(self, pulses_us: list[int], now_s: float, timeout_s: float) -> None:
        """RC_CHANNELS_OVERRIDE's chan1_raw..chan18_raw (fewer for MAVLink 1)."""
        for i, v in enumerate(pulses_us[:CHANNELS]):
            release = v == 0 if i < 8 else v == UINT16_MAX - 1
            if release:
                self._override[i] = None
            elif PULSE_MIN_US <= v <= PULSE_MAX_US:
                self._override[i], self._until_s[i] = v, now_s + timeout_s

    def manual(self, x: int, y: int, z: int, r: int, now_s: float, timeout_s: float) -> None:
        """MANUAL_CONTROL (x, y, r in -1000..1000, z in 0..1000; INT16_MAX: not sent) on 1..4."""
        def pulse(v: int, centre: float, half: float, sign: float = 1.0) -> int:
            return UINT16_MAX if v == 32767 else int(round(centre + sign * v * half / 1000.0))
        self.override([pulse(y, 1500, 500), pulse(x, 1500, 500, -1.0), pulse(z, 1000, 1000),
                       pulse(r, 1500, 500)], now_s, timeout_s)

    def pulses_us(self, now_s: float) -> tuple[int, ...]:
        """Every channel's pulse now (us)."""
        if self._override.count(None) == CHANNELS:  # no override held: every channel rests
            return REST_US
        return tuple(o if o is not None and now_s <= t else rest
                     for o, t, rest in zip(self._override, self._until_s, REST_US))
