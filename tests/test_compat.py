"""The patches of Brax and JAX in ``crane_mjx.learn._compat`` fail loudly when Brax changes what they replace."""

from __future__ import annotations

import pytest

from crane_mjx.learn import _compat


def test_the_installed_brax_calls_what_the_patches_replace():
    _compat.check_brax()  # raises BraxChanged otherwise


def test_a_brax_whose_evaluator_keeps_no_donated_buffer_is_refused(monkeypatch):
    from crane_mjx.learn._brax import acting

    def __init__(self, *args, **kwargs):  # an Evaluator that keeps its eval states under another name
        self._eval_states = None

    monkeypatch.setattr(acting.Evaluator, "__init__", __init__)
    with pytest.raises(_compat.BraxChanged, match="Evaluator.__init__ sets _eval_state_to_donate"):
        _compat.patch_brax_evaluator()
    assert acting.Evaluator.__init__ is __init__  # not patched


def test_a_brax_with_another_pmap_axis_name_is_refused(monkeypatch):
    import jax

    from crane_mjx.learn._brax import ppo

    monkeypatch.setattr(ppo, "_PMAP_AXIS_NAME", "devices")
    before = jax.device_put_replicated if hasattr(jax, "device_put_replicated") else None
    with pytest.raises(_compat.BraxChanged, match="_PMAP_AXIS_NAME == 'i'"):
        _compat.patch_jax()
    assert getattr(jax, "device_put_replicated", None) is before


def test_training_episode_metrics_compile_nothing_on_the_host():
    """brax's EpisodeMetricsLogger, fed what its jax.debug.callback hands it (jax Arrays), picks the finished
    episodes by a boolean mask; on jax Arrays each new count of finished episodes compiled a program. Patched,
    a run of callbacks with changing counts compiles nothing and buffers what NumPy input buffers."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from crane_mjx._xla import CompilationCounter
    from crane_mjx.learn._brax import brax_logger

    _compat.patch_brax_episode_metrics()
    rng = np.random.default_rng(0)
    calls = []
    for n_done in (1, 2, 3, 5, 8):  # a different number of finished episodes in every callback
        dones = np.zeros((6, 4), np.float32)
        dones.flat[rng.choice(24, n_done, replace=False)] = 1.0
        metrics = {"length": rng.random((6, 4), np.float32), "success_per_step": rng.random((6, 4), np.float32)}
        calls.append((metrics, dones, {"kl_mean": np.float32(0.01 * n_done)}))
    on_device = [jax.tree.map(jnp.asarray, c) for c in calls]
    patched = brax_logger.EpisodeMetricsLogger(steps_between_logging=1e9)
    patched.update_episode_metrics(*on_device[0])  # compiles its jnp.sum(dones) once, as a training's first update
    counter = CompilationCounter()
    for metrics, dones, train in on_device[1:]:
        patched.update_episode_metrics(metrics, dones, train)
    assert counter.lowerings == 0
    reference = brax_logger.EpisodeMetricsLogger(steps_between_logging=1e9)
    for metrics, dones, train in calls:
        reference.update_episode_metrics(metrics, dones, train)
    assert patched._ep_metrics_buffer.keys() == reference._ep_metrics_buffer.keys() == {"length", "success_per_step"}
    for name, values in reference._ep_metrics_buffer.items():
        assert len(values) == 19
        np.testing.assert_allclose(list(patched._ep_metrics_buffer[name]), list(values), rtol=1e-6)
    kl_means = [list(logger._train_metrics_buffer["kl_mean"]) for logger in (patched, reference)]
    assert kl_means[0] == pytest.approx(kl_means[1])
