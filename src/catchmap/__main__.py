"""`python -m catchmap`: the command line (:mod:`catchmap.cli`)."""

import sys

from catchmap.cli import main

if __name__ == "__main__":
    sys.exit(main())
