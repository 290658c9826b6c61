"""The fake simulator's dashboard in a process of its own, limited to 1024 descriptors.

``python3 -m tests.web.fdchild`` lowers its RLIMIT_NOFILE soft limit to :data:`FD_LIMIT`
(the common default), starts a :class:`~tests.web.fakesim.SimThread`, prints the dashboard's
port, then answers one line per command read from stdin:

- ``fds``: the descriptors the process holds;
- ``files``: ``ok`` if :data:`FILES` files can be open at once, written and read back (as a
  parameter save or a log needs), else the error;
- ``quit`` (or end of input): stop the dashboard and exit.
"""

from __future__ import annotations

import os
import resource
import sys
import tempfile

from tests.web.fakesim import SimThread

FD_LIMIT = 1024
FILES = 50


def open_fds() -> str:
    """The number of descriptors held (or the error, if even that fails)."""
    try:
        return str(len(os.listdir("/proc/self/fd")))
    except OSError as exc:
        return f"{type(exc).__name__}: {exc}"


def write_files() -> str:
    """Open FILES files at once, write and read each back; ``ok`` or the error."""
    try:
        with tempfile.TemporaryDirectory() as folder:
            handles = [open(os.path.join(folder, f"f{i}"), "w+") for i in range(FILES)]
            try:
                for f in handles:
                    f.write("PARAM 1.0\n")
                    f.flush()
                    f.seek(0)
                    assert f.read() == "PARAM 1.0\n"
            finally:
                for f in handles:
                    f.close()
        return "ok"
    except OSError as exc:
        return f"{type(exc).__name__}: {exc}"


def main() -> int:
    hard = resource.getrlimit(resource.RLIMIT_NOFILE)[1]
    resource.setrlimit(resource.RLIMIT_NOFILE, (min(FD_LIMIT, hard), hard))
    with SimThread() as st:
        print(st.dash.port, flush=True)
        for line in sys.stdin:
            command = line.strip()
            if command == "fds":
                print(open_fds(), flush=True)
            elif command == "files":
                print(write_files(), flush=True)
            elif command == "quit":
                break
    return 0


if __name__ == "__main__":
    sys.exit(main())
