"""The live dashboard: simulator signals over a websocket, and the page that plots them.

``Dashboard(sim, host, port, token, rate_hz)`` serves the page and the frames on one port;
``sim`` is anything that implements :class:`SimControl`. See docs/dashboard.md.
"""

from mavhexa.web.server import Dashboard
from mavhexa.web.simcontrol import SimControl

__all__ = ["Dashboard", "SimControl"]
