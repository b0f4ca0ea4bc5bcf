"""``python -m hilbridge``: the ``hilbridge`` command."""

import sys

from hilbridge.cli_main import main

sys.exit(main())
