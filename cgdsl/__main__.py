"""``python -m cgdsl``: the command line (same as the ``cgdsl`` script)."""

import sys

from cgdsl.cli import main

sys.exit(main())
