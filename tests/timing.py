"""The one timeout factor of the suite: MAVHEXA_TIMEOUT_FACTOR (default 1) scales every wall-clock
wait, for slow machines."""

import os

TIMEOUT_FACTOR = float(os.environ.get("MAVHEXA_TIMEOUT_FACTOR", "1"))
