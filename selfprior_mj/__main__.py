"""``python -m selfprior_mj``: the ``selfprior-mj`` command."""

import sys

from selfprior_mj.cli import main

if __name__ == "__main__":
    sys.exit(main())
