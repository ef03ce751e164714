"""Export a policy to ONNX and check the file against the JAX policy: parity on recorded study observations,
single-observation latency on one CPU thread, file size.

    python scripts/deploy_check.py POLICY OUT [episodes]     # default 16 study episodes (8 left, 8 right)

Writes OUT/policy.onnx, OUT/policy_io.json/.md (crane_mjx.export --format onnx) and OUT/check.json:

* parity: episodes of the study's task in its training group (seed 0, native physics) run with the JAX policy;
  at every control step of every episode while it runs, the observation; on all of them the action in [-1, 1]
  from onnxruntime (crane_mjx.deploy) against the JAX policy's clipped action: max and mean |difference|;
* latency: one observation at a time, onnxruntime with 1 intra-op thread, 10,000 calls after 500 warm-up
  calls: median and 99th percentile in microseconds, against the 20 ms control period;
* the file's size in bytes.

Run it on an idle machine for the latency.  The in-the-loop check is ``crane_mjx.evaluate --policy-onnx OUT``
beside ``--policy POLICY`` on the same episodes (docs/deployment.md).
"""

import crane_mjx  # noqa: F401  (XLA flags before JAX)

# isort: split
import argparse
import pathlib
import shlex
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from crane_mjx import deploy, files
from crane_mjx.learn import onnx_export, policy
from crane_mjx.provenance import environment_info, git_commit
from crane_mjx.sim.env import CraneLiftEnv
from crane_mjx.study.conditions import eval_env_config
from crane_mjx.study.runner import split_sides


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("policy", type=pathlib.Path, help="a trained policy's directory (crane_mjx.train --logdir)")
    parser.add_argument("out", type=pathlib.Path, help="folder for policy.onnx, policy_io.json/.md and check.json")
    parser.add_argument("episodes", type=int, nargs="?", default=16, help="study episodes for parity (default 16)")
    given = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(given)
    source, out, episodes = args.policy, args.out, args.episodes
    onnx_export.export_onnx(source, out)
    pi = policy.load(source)
    runtime = deploy.ResidualPolicy(out, threads=1)
    cfg = eval_env_config(pi, backend="native")
    env = CraneLiftEnv(cfg)
    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.PRNGKey(0), i))(jnp.arange(episodes))
    sides = jnp.asarray(split_sides(episodes, "both"))

    @jax.jit
    def record():
        state = jax.vmap(env.reset_side)(keys, sides)

        def body(carry, _):
            s, alive = carry
            nxt = jax.vmap(env.step)(s, pi.fn(s.obs))
            return (nxt, alive & ~nxt.done), (s.obs, alive)

        _, (obs, alive) = jax.lax.scan(
            body, (state, jnp.ones(episodes, bool)), None, length=cfg.termination.episode_steps
        )
        return obs, alive

    obs, alive = jax.device_get(record())
    obs = np.asarray(obs)[np.asarray(alive)]
    jax_action = np.asarray(jnp.clip(pi.fn(jnp.asarray(obs)), -1.0, 1.0))
    onnx_action = runtime.action(obs)
    diff = np.abs(onnx_action - jax_action)

    one = obs[:1]
    for _ in range(500):
        runtime.residual(one)
    times = np.empty(10_000)
    for i in range(times.size):
        t = time.perf_counter()
        runtime.residual(one)
        times[i] = time.perf_counter() - t

    result = {
        "command": shlex.join(["python", "scripts/deploy_check.py", *given]),
        "commit": git_commit(),
        "environment": environment_info(),
        "policy": {"path": str(source), "step": pi.step, "residual_space": cfg.residual.space},
        "parity": {
            "episodes": episodes,
            "observations": int(obs.shape[0]),
            "max_abs_diff_action_units": float(diff.max()),
            "mean_abs_diff_action_units": float(diff.mean()),
        },
        "latency_us": {
            "threads": 1,
            "calls": int(times.size),
            "median": float(1e6 * np.median(times)),
            "p99": float(1e6 * np.percentile(times, 99)),
            "control_period_us": 1e6 * cfg.control_dt,
        },
        "file_bytes": (out / onnx_export.ONNX_FILE).stat().st_size,
    }
    files.write_json(out / "check.json", result)
    print(result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
