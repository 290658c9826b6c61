"""The shells: the thin I/O around :mod:`mavhexa.core`.

What may live here: what paces time and moves bytes, and nothing that decides how the vehicle
behaves. ``runtime`` (the asyncio loop that steps the vehicle and serves its links), ``cli`` (the
``mavhexa`` command), ``udp`` (the endpoints), ``tlog`` (telemetry logs), ``paramfile`` (the
parameter file, saved atomically), ``configfile`` (TOML configuration files) and ``dashboard``
(the websocket server and the page in ``static/``).
"""
