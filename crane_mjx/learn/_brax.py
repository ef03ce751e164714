"""The parts of Brax the package uses, imported in one place: MJX first, without the lines its optional Warp
back-end prints (``crane_mjx.sim._mjx``), because Brax imports ``mujoco.mjx`` itself.  Importing this module
imports JAX, so the modules that need Brax import it inside the functions that use it, after the command
line has been checked and the host devices set."""

from crane_mjx.sim import _mjx  # noqa: F401  (before brax, which imports mujoco.mjx)

# isort: split
from brax.training import acting
from brax.training import distribution as brax_distribution
from brax.training import logger as brax_logger
from brax.training import networks as brax_networks
from brax.training.acme import running_statistics, specs
from brax.training.agents.ppo import losses as ppo_losses
from brax.training.agents.ppo import networks as ppo_networks
from brax.training.agents.ppo import train as ppo

__all__ = [
    "acting",
    "brax_distribution",
    "brax_logger",
    "brax_networks",
    "ppo",
    "ppo_losses",
    "ppo_networks",
    "running_statistics",
    "specs",
]
