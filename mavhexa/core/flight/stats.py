"""Flight statistics, accumulated in the compiled loop: what a campaign, a tuning trial or a
test reduces a flight to, without a Python step per tick.

The block (``ST_*`` offsets in :mod:`mavhexa.core.flight.layout`) is off until the caller
starts it (:func:`start`, with the loss-of-control thresholds); it then adds up, each tick after
the plant's step:

- while the caller's *hold* flag is set (the windows where a set point should be held): the
  squared altitude, yaw (deg) and horizontal errors (m) against the set point block, their
  peaks, and the ticks held;
- off the ground: the squared distance (m) to the shaped reference (the trajectory the
  controller is given, whatever the set point), its peak, and the ticks;
- always: the commanded rotor speeds' total variation (sum over ticks and rotors of
  |Δω_cmd|, rad/s), the ticks the mixer saturated, and the ticks counted;
- loss of control, as the autopilot's failsafe judges it: the time the vehicle has been off its
  shaped reference by more than ``lost_m`` (latched once it reaches ``lost_s``), and the time it
  has been off and on the ground (latched as a crash at ``crash_s``).
"""

from __future__ import annotations

import math

from mavhexa.core.flight.jit import kernel, standalone_kernel
from mavhexa.core.flight.layout import (
    C_N,
    F_GROUND,
    F_SATURATED,
    K_EUL,
    K_POS,
    S_CMD,
    S_SHAPER,
    S_SP,
    ST_AIR,
    ST_CHATTER,
    ST_CRASH_S,
    ST_CRASHED,
    ST_DOWN_S,
    ST_HELD,
    ST_HOLD,
    ST_LOST,
    ST_LOST_M,
    ST_LOST_S,
    ST_MAX_ALT,
    ST_MAX_HORIZ,
    ST_MAX_TRACK,
    ST_OFF_S,
    ST_ON,
    ST_PREV,
    ST_PRIMED,
    ST_SATURATED,
    ST_SIZE,
    ST_SQ_ALT,
    ST_SQ_HORIZ,
    ST_SQ_TRACK,
    ST_SQ_YAW,
    ST_TICKS,
)
from mavhexa.core.flight.layout import S_STATS as S

DEG_PER_RAD = 180.0 / math.pi


@standalone_kernel
def start(st, lost_m, lost_s, crash_s):
    """Zero the block and turn it on, with the loss-of-control thresholds (m, s, s)."""
    for i in range(ST_SIZE):
        st[S + i] = 0.0
    st[S + ST_ON], st[S + ST_LOST_M] = 1.0, lost_m
    st[S + ST_LOST_S], st[S + ST_CRASH_S] = lost_s, crash_s


@kernel
def accumulate(st, c, dt):
    """Add this tick (dt s) to the block."""
    n = int(c[C_N])
    if st[S + ST_PRIMED] != 0.0:
        for i in range(n):
            st[S + ST_CHATTER] += abs(st[S_CMD + i] - st[S + ST_PREV + i])
    for i in range(n):
        st[S + ST_PREV + i] = st[S_CMD + i]
    st[S + ST_PRIMED] = 1.0
    st[S + ST_TICKS] += 1.0
    if st[F_SATURATED] != 0.0:
        st[S + ST_SATURATED] += 1.0
    if st[S + ST_HOLD] != 0.0:
        alt = st[S_SP + 2] - st[K_POS + 2]  # up is -down
        d = st[K_EUL + 2] - st[S_SP + 3]
        yaw = math.atan2(math.sin(d), math.cos(d)) * DEG_PER_RAD
        dn, de = st[K_POS] - st[S_SP], st[K_POS + 1] - st[S_SP + 1]
        horiz = dn * dn + de * de
        st[S + ST_HELD] += 1.0
        st[S + ST_SQ_ALT] += alt * alt
        st[S + ST_SQ_YAW] += yaw * yaw
        st[S + ST_SQ_HORIZ] += horiz
        alt_abs = abs(alt)
        if alt_abs > st[S + ST_MAX_ALT]:
            st[S + ST_MAX_ALT] = alt_abs
        dist = math.sqrt(horiz)
        if dist > st[S + ST_MAX_HORIZ]:
            st[S + ST_MAX_HORIZ] = dist
    off = 0.0
    for i in range(3):
        e = st[S_SHAPER + 3 * i] - st[K_POS + i]
        off += e * e
    track = math.sqrt(off)
    if st[F_GROUND] == 0.0:
        st[S + ST_AIR] += 1.0
        st[S + ST_SQ_TRACK] += off
        if track > st[S + ST_MAX_TRACK]:
            st[S + ST_MAX_TRACK] = track
    if track > st[S + ST_LOST_M]:
        st[S + ST_OFF_S] += dt
        st[S + ST_DOWN_S] = st[S + ST_DOWN_S] + dt if st[F_GROUND] != 0.0 else 0.0
    else:
        st[S + ST_OFF_S], st[S + ST_DOWN_S] = 0.0, 0.0
    if st[S + ST_OFF_S] >= st[S + ST_LOST_S]:
        st[S + ST_LOST] = 1.0
    if st[S + ST_DOWN_S] >= st[S + ST_CRASH_S]:
        st[S + ST_CRASHED] = 1.0
