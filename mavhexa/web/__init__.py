"""The live dashboard: simulator signals over a websocket, and the page that plots them.

``Dashboard(sim, host, port, token, rate_hz)`` serves the page and the frames on one port;
``sim`` is anything that implements :class:`Simulator`. See docs/dashboard.md.
"""

from mavhexa.web.server import Dashboard
from mavhexa.web.simulator import Simulator

__all__ = ["Dashboard", "Simulator"]
