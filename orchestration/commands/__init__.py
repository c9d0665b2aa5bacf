"""The bodies of the ``quadtrack`` subcommands, one module per group; the argument parsing
and the one error boundary are in :mod:`quadtrack.orchestration.cli`.

A command takes the parsed arguments and returns its exit status; it raises
:class:`~quadtrack.contract.errors.UsageError` for the user's mistakes (exit 2) and lets
:class:`~quadtrack.contract.errors.RunError` through for a failed run (exit 1).
"""

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
