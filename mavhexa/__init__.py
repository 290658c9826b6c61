"""mavhexa: a simulated hexacopter that speaks MAVLink.

Pure and deterministic, time, randomness and bytes being arguments (nothing reads a clock, opens
a file or a socket; ``tests/test_core_purity.py`` checks it): the flight core ``core``, the
frame table and environment ``model``, ``params``, ``frames``, ``vehicle`` and ``batch``, the
MAVLink vehicle ``autopilot``, and of ``link`` and ``web`` the framing, signing, session and
dashboard messages. The shells that move bytes and pace time: ``runtime`` and ``cli``,
``link.udp``, ``link.tlog``, ``link.paramfile``, ``configfile`` and ``web.server``. Above both:
``testing`` (the pytest plugin) and the package ``ground_tools``. docs/architecture.md has the
picture.
"""

__version__ = "0.1.0"
