"""Regression: the nominal controller's first 6 s of two fixed episodes must not change silently."""

import json

import numpy as np
import pytest
from regression_reference import REFERENCE, compute


@pytest.mark.slow(seconds=5)
def test_nominal_episode_matches_reference(env, batched):
    expected = json.loads(REFERENCE.read_text())
    got = compute(env, batched)
    for e, g in zip(expected["rows"], got["rows"], strict=True):
        assert e["step"] == g["step"]
        for key, tol in (("tcp", 5e-3), ("hook", 5e-3), ("container", 2e-3)):
            np.testing.assert_allclose(g[key], e[key], atol=tol, err_msg=f"{key} at step {e['step']}")
        np.testing.assert_allclose(g["swing"], e["swing"], atol=np.radians(0.2), err_msg=f"swing at {e['step']}")
        assert np.all(np.abs(np.array(g["reached"]) - np.array(e["reached"])) <= 1)
