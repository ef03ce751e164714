"""``python -m crane_mjx.diagnose``: command-line entry point; the code is :mod:`crane_mjx.learn.diagnose`."""

import sys

from crane_mjx.cli import run_main
from crane_mjx.learn.diagnose import main

if __name__ == "__main__":
    sys.exit(run_main(main))
