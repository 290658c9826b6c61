"""``python -m mavhexa``: the same as the ``mavhexa`` command."""

import sys

from mavhexa.shell.cli import main

sys.exit(main())
