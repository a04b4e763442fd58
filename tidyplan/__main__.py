"""``python -m tidyplan``: the same command line as the ``tidyplan`` console script."""

import sys

from tidyplan.cli.app import main

if __name__ == "__main__":
    sys.exit(main())
