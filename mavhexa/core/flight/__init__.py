"""The flight core, written once: plain functions over floats and flat arrays.

Every law, the plant, the mixer and the environment live here, in the subset of Python that
numba compiles. :mod:`mavhexa.core.flight.jit` compiles them when numba is there and leaves them plain
Python otherwise (or under ``MAVHEXA_JIT=0``); both give the same bits. Nothing here reads a
clock, a socket or a random generator: time, noise and set points are arguments.
"""
