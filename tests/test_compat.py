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
