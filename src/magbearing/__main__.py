"""``python -m magbearing``: the command line (``magbearing.cli``)."""

import sys

from magbearing.cli import main

if __name__ == "__main__":
    sys.exit(main())
