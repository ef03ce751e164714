"""``python -m crane_mjx.sweep``: command-line entry point; the code is :mod:`crane_mjx.study.sweep`."""

import sys

from crane_mjx.cli import run_main
from crane_mjx.study.sweep import main

if __name__ == "__main__":
    sys.exit(run_main(main))
