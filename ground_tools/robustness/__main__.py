"""``python -m ground_tools.robustness``: see :mod:`ground_tools.robustness.cli`."""

import sys

from ground_tools.robustness.cli import main

sys.exit(main())
