"""The whole flight core for one tick, and for many vehicles at once.

:func:`tick` is one step of one vehicle: the environment sample, the disturbance truth, the
reference shaping, the controller, the mixer, the plant and the NaN guard (and, when started,
the flight statistics). :func:`run_batch`
steps N independent vehicles (rows of 2-D buffers) by up to K ticks each (:func:`run_ticks`),
in parallel across the cores when compiled; vehicle k of a batch does exactly what
:func:`tick` does to it alone.
"""

from __future__ import annotations

import numpy as np

from mavhexa.core.flight import control, nav, plant, sensors, stats
from mavhexa.core.flight.environment import env_sample, refill
from mavhexa.core.flight.guidance import LEASH_M, YAW_LEASH_RAD, carrot, shape, shape_xy, yaw_carrot
from mavhexa.core.flight.jit import borrow, kernel, parallel_kernel, prange, standalone_kernel
from mavhexa.core.flight.layout import (
    C_FAILED,
    C_MIXER,
    C_N,
    C_NAV,
    C_SENSE,
    C_SHAPERS,
    F_ARMED,
    F_NAN,
    F_SATURATED,
    F_TIME,
    K_POS,
    K_VEL,
    N_EUL,
    N_POS,
    N_VEL,
    NAN_REJECT,
    NEED_NOISE,
    O_MOMENT,
    O_THRUST,
    S_CMD,
    S_ENV,
    S_MIX,
    S_OUT,
    S_SCRATCH,
    S_SHAPER,
    S_SP,
    S_STATS,
    SP_ATTITUDE,
    SP_VEL_FF,
    SP_YAW,
    SP_YAW_RATE_FF,
    ST_ON,
)
from mavhexa.core.flight.mixer import mix


@standalone_kernel
def hold_reference_here(st):
    """Shapers at the current position and heading, the controller reset (on arming and
    disarming: the reference starts from where the vehicle is)."""
    for i in range(4):
        st[S_SHAPER + 3 * i] = st[N_POS + i] if i < 3 else st[N_EUL + 2]
        st[S_SHAPER + 3 * i + 1], st[S_SHAPER + 3 * i + 2] = 0.0, 0.0
    control.reset(st)


@kernel
def shape_reference(st, c, dt):
    """Move the set point block by its feed-forward rates (on the leash), then advance the
    reference towards it: north and east together (or, when the attitude is given, along with
    the vehicle, so that nothing winds up), then down and yaw."""
    for i in range(3):
        rate = st[S_SP + SP_VEL_FF + i]
        if rate != 0.0:
            st[S_SP + i] = carrot(st[S_SP + i], rate, dt, st[N_POS + i], LEASH_M)
    rate = st[S_SP + SP_YAW_RATE_FF]
    if rate != 0.0:
        st[S_SP + SP_YAW] = yaw_carrot(st[S_SP + SP_YAW], rate, dt, st[N_EUL + 2], YAW_LEASH_RAD)
    k = C_SHAPERS
    if st[S_SP + SP_ATTITUDE] != 0.0:
        for i in range(2):
            at = S_SHAPER + 3 * i
            st[at], st[at + 1], st[at + 2] = st[N_POS + i], st[N_VEL + i], 0.0
    else:
        shape_xy(st, S_SHAPER, st[S_SP], st[S_SP + 1], dt, c[k], c[k + 2], c[k + 3], c[k + 4],
                 st[S_SP + 4], st[S_SP + 5])
    for i in range(2, 4):
        k = C_SHAPERS + 5 * i
        shape(st, S_SHAPER + 3 * i, st[S_SP + i], dt, c[k], c[k + 1], c[k + 2], c[k + 3],
              c[k + 4], st[S_SP + 4 + i], i == 3)


@kernel
def tick(st, c, es, ec, dt, armed):
    """One step of dt (s). ``armed``: fly to the set point block (else the motors stop).

    Returns bits: NEED_NOISE (the environment's noise block is used up: refill it before the
    next tick), NAN_REJECT (the new state was not finite and was dropped).
    """
    st, c, es, ec = borrow(st), borrow(c), borrow(es), borrow(ec)  # no reference counts
    result = 0
    if env_sample(es, ec, st[F_TIME], dt, st[K_POS], st[K_POS + 1], st[K_POS + 2], st[K_VEL],
                  st[K_VEL + 1], st[K_VEL + 2], st, S_ENV):
        result |= NEED_NOISE
    control.disturbance_truth(st, c)
    n = int(c[C_N])
    if armed != (st[F_ARMED] != 0.0):  # armed or disarmed: start from where it is
        hold_reference_here(st)
    st[F_ARMED] = 1.0 if armed else 0.0
    st[F_SATURATED] = 0.0
    if armed:
        shape_reference(st, c, dt)
        control.update(st, c, dt)
        o = S_OUT
        st[F_SATURATED] = float(mix(c, C_MIXER, st[o + O_THRUST], st[o + O_MOMENT],
                                    st[o + O_MOMENT + 1], st[o + O_MOMENT + 2], st, S_MIX, st,
                                    S_SCRATCH))
    else:
        for i in range(n):
            st[S_MIX + i] = 0.0
    for i in range(n):
        st[S_CMD + i] = 0.0 if c[C_FAILED + i] != 0.0 else st[S_MIX + i]
    if not plant.step(st, c, dt):
        st[F_NAN] += 1.0
        result |= NAN_REJECT
    st[F_TIME] += dt
    plant.kinematics(st, c)
    if c[C_SENSE] != 0.0:
        sensors.sample(st, c, es, dt)
        nav.estimate(st, c, dt)
    if c[C_NAV] != 0.0:
        nav.view_estimate(st)
    else:
        nav.view_truth(st)
    if st[S_STATS + ST_ON] != 0.0:
        stats.accumulate(st, c, dt)
    return result


@standalone_kernel
def run_ticks(st, c, es, ec, rng, dt, armed, ticks):
    """``ticks`` ticks of dt (s) of one vehicle, its noise block refilled from ``rng`` (its
    environment's numpy Generator) whenever it is used up. The tick is inlined into this loop
    (as a call from the parallel loop, it would cost a tenth more)."""
    for _ in range(ticks):
        if tick(st, c, es, ec, dt, armed) & NEED_NOISE:
            refill(es, rng)


@standalone_kernel
def run_rows(st, c, es, ec, rngs, dt, armed, ticks):
    """As :func:`run_batch`, one vehicle after another on the calling thread: for a small batch
    (a swarm's one tick), where waking the other cores would cost more than they give."""
    for k in range(st.shape[0]):
        run_ticks(st[k], c[k], es[k], ec[k], rngs[k], dt, armed[k] != 0.0, ticks[k])


@parallel_kernel
def run_batch(st, c, es, ec, rngs, dt, armed, ticks):
    """Step each vehicle k (row k of st, c, es, ec; its generator ``rngs[k]``) by ``ticks[k]``
    ticks of dt (s), armed where ``armed[k]`` is nonzero."""
    for k in prange(st.shape[0]):
        rng = rngs[np.int64(k)]  # a parallel loop's index is unsigned, a typed list's signed
        run_ticks(st[k], c[k], es[k], ec[k], rng, dt, armed[k] != 0.0, ticks[k])
