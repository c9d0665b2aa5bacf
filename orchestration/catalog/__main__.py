"""``python -m quadtrack.orchestration.catalog``: write every shipped system file again
(orchestration/systems/) from the block contracts and the scenario table."""

import sys

from .systems import write

if __name__ == "__main__":
    for path in write():
        print(path)
    sys.exit(0)
