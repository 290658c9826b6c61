"""mavhexa: a simulated hexacopter that speaks MAVLink.

``core``: the pure core, deterministic, time, randomness and bytes being arguments (nothing
reads a clock, opens a file or a socket; ``tests/test_core_purity.py`` checks it). ``shell``:
the thin I/O that paces time and moves bytes (the runtime, the command line, UDP, tlogs,
parameter and config files, the dashboard's server). ``numba_setup``: the process's compile
switch, read once by the core's compiler. Above both: ``testing`` (the pytest plugin) and the
package ``ground_tools``. docs/architecture.md has the picture.
"""

__version__ = "0.1.0"
