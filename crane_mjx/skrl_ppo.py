"""``python -m crane_mjx.skrl_ppo``: command-line entry point; the code is :mod:`crane_mjx.learn.skrl_ppo`."""

import sys

from crane_mjx.cli import run_main
from crane_mjx.learn.skrl_ppo import main

if __name__ == "__main__":
    sys.exit(run_main(main))
