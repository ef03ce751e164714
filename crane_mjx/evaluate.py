"""``python -m crane_mjx.evaluate``: command-line entry point; the code is :mod:`crane_mjx.study.evaluate`."""

import sys

from crane_mjx.cli import run_main
from crane_mjx.study.evaluate import main

if __name__ == "__main__":
    sys.exit(run_main(main))
