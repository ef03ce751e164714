"""``python -m crane_mjx.grid``: command-line entry point; the code is :mod:`crane_mjx.cluster.grid`."""

import sys

from crane_mjx.cli import run_main
from crane_mjx.cluster.grid import main

if __name__ == "__main__":
    sys.exit(run_main(main))
