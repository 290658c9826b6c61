"""The live dashboard's pure half: the frames it sends (``messages``), the controls it takes
(``controls``), who may take them (``access``) and what it needs of a simulator (``simulator``).
The server that carries them over a websocket is :mod:`mavhexa.shell.dashboard`; see
docs/dashboard.md."""

from mavhexa.core.dashboard.simulator import Simulator

__all__ = ["Simulator"]
