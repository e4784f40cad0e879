"""Run the command line as `python -m ladder_fast` (same as the `ladder-fast` script)."""

import sys

from ladder_fast.cli import main

if __name__ == "__main__":
    sys.exit(main())
