"""The simulated task: MJCF model and kinematics, the pure-functional environment (``reset``/``step``), the
nominal controller (admittance + anti-swing + IK), the reference trajectory, observations, rewards,
terminations and domain randomisation.  Everything here is a jittable pure function of JAX arrays."""
