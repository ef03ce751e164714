"""``python -m crane_mjx.curves``: command-line entry point; the code is :mod:`crane_mjx.learn.curves`."""

import sys

from crane_mjx.cli import run_main
from crane_mjx.learn.curves import main

if __name__ == "__main__":
    sys.exit(run_main(main))
