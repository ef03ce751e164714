"""``mujoco.mjx``, imported without the two lines its optional Warp back-end prints to stdout when
``warp-lang`` is not installed ("Failed to import warp ..."): this project uses MJX's JAX implementation only,
so the message says nothing to a user of it and would otherwise open the output of every command."""

import contextlib
import io

with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx

__all__ = ["mjx"]
