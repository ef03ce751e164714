"""Learning the residual policy: the Brax training wrapper, typed PPO presets, the training CLI and its
Ctrl-C handling, Orbax checkpoints, the policy loader, export of a small policy folder with its interface
description, learning-curve measures and the learning diagnostics."""
