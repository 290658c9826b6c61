"""mavhexa: a simulated hexacopter that speaks MAVLink.

The core (``params``, ``frames``, ``model``, ``control``, ``vehicle``) is pure and
deterministic: time, randomness and bytes are arguments, and nothing in it reads a clock
or opens a socket.
"""

__version__ = "0.1.0"
