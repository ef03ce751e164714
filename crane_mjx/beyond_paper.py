"""``python -m crane_mjx.beyond_paper``: command-line entry point; the code is :mod:`crane_mjx.study.beyond_paper`."""

import sys

from crane_mjx.cli import run_main
from crane_mjx.study.beyond_paper import main

if __name__ == "__main__":
    sys.exit(run_main(main))
