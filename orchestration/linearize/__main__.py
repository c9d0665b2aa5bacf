"""``python -m orchestration.linearize``: see :func:`orchestration.linearize.cli.main`."""

import sys

from .cli import main

sys.exit(main())
