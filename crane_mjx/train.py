"""``python -m crane_mjx.train``: command-line entry point; the code is :mod:`crane_mjx.learn.train`."""

import sys

from crane_mjx.cli import run_main
from crane_mjx.learn.train import main

if __name__ == "__main__":
    sys.exit(run_main(main))
