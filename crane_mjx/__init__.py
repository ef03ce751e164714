"""crane_mjx: residual RL for waste-container lifting with a loader crane, in MuJoCo MJX + JAX.

Importing the package sets the XLA CPU flag MJX needs *before* JAX initialises (see
``crane_mjx._xla``), so ``import crane_mjx`` must come before the first ``import jax`` in a program
that wants it; every CLI of the package does this.
"""

from crane_mjx import _xla

_xla.configure()

__version__ = "0.1.0"
