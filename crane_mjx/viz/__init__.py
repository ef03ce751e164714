"""Seeing the crane: episodes rendered off-screen with ``mujoco.Renderer`` to MP4 or GIF.

``gl`` picks and checks the OpenGL back-end before MuJoCo loads, ``scene`` replays recorded states and draws
the cameras and the overlay, ``video`` writes the files, ``render`` is the command line
(``python -m crane_mjx.render``). Nothing outside this package needs OpenGL.
"""
