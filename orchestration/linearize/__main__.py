"""``python -m quadtrack.orchestration.linearize``: see
:func:`quadtrack.orchestration.linearize.cli.main`."""

import sys

from .cli import main

sys.exit(main())
