"""What one PPO minibatch step of a preset costs, per value-network size and activation: Brax's loss, its gradient,
the optimiser.

    python scripts/update_step_cost.py [--preset paper] [--value-hidden 256,256,128 128,64,32]
        [--activations swish] [--steps 20] [--repeats 6] [--json out.json]

One process: for each value-network size the same jitted step (``brax.training.agents.ppo.losses.compute_ppo_loss``
with the preset's networks, observation layout and PPO constants; gradient clipping and Adam as Brax's train
makes them) on one minibatch of the preset's shape (``batch_size`` envs x ``unroll_length`` steps) of random
observations, compiled first, then timed ``--steps`` steps at a time, the variants (every value size with every
activation of both networks) taking turns ``--repeats`` times so that a machine whose speed drifts slows every
variant alike. The median of the turns is reported, with the cost of
one PPO update (``num_minibatches`` x ``num_updates_per_batch`` of these steps) and its ratio to the first variant.

Beside the times, the work: multiply-adds per sample of the policy and value networks (their dense kernels'
sizes) and the FLOPs of one step, counted as 6 per multiply-add and sample (2 forward, 4 backward; XLA's cost
analysis of the compiled step, also recorded, counts its FLOPs, transcendentals and bytes itself), against
this machine's own matrix-multiply rate on a (minibatch x 256) @ (256 x 256) product, the value network's
widest layer, timed in the same turns: a step that runs near that rate gets cheaper only with fewer FLOPs.

What it leaves out: the rollout, the data shuffling between passes and the normaliser update (the update's
other parts, ``scripts/train_loop_parts.py`` measures the whole); a loss's cost does not depend on the values of
the data or the parameters, so random ones stand for a run's.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import pathlib
import sys
import time

import crane_mjx  # noqa: F401  (XLA flags before JAX)


def _sizes(text: str) -> tuple[int, ...]:
    try:
        sizes = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"layer widths separated by commas, e.g. 256,256,128, got {text!r}") from None
    if not sizes or min(sizes) < 1:
        raise argparse.ArgumentTypeError(f"layer widths must be >= 1, got {text!r}")
    return sizes


def _activations() -> tuple[str, ...]:
    """The names ``NetworkConfig.activation`` admits (its Literal), as ``crane_mjx.train --activation`` takes them."""
    import typing

    from crane_mjx.learn.ppo_config import NetworkConfig

    return typing.get_args(typing.get_type_hints(NetworkConfig)["activation"])


def build_step(cfg, value_hidden: tuple[int, ...], activation: str = "swish"):
    """(jitted step(params, opt_state, key) -> (params, opt_state), params, opt_state) for one value size and
    one activation of both networks."""
    import jax
    import jax.numpy as jnp
    import optax
    from brax.training import types

    from crane_mjx.learn import networks, wrappers
    from crane_mjx.learn._brax import ppo_losses, running_statistics, specs
    from crane_mjx.learn.ppo_config import ppo_kwargs
    from crane_mjx.sim.config import action_size as residual_action_size

    p = cfg.ppo
    net = dataclasses.replace(p.network, value_hidden=value_hidden, activation=activation)
    size = wrappers.observation_size(net)
    action_size = residual_action_size(cfg.env.residual)
    ppo_net = networks.network_factory(net)(size, action_size, preprocess_observations_fn=running_statistics.normalize)
    key = jax.random.PRNGKey(0)
    shapes = size if isinstance(size, dict) else {"state": (size,)}
    b, t = p.batch_size, p.unroll_length
    obs = {k: jax.random.normal(jax.random.fold_in(key, i), (b, t, *v)) for i, (k, v) in enumerate(shapes.items())}
    if "residual_active" in obs:
        obs["residual_active"] = jnp.ones((b, t, 1))
    if not isinstance(size, dict):
        obs = obs["state"]
        norm = running_statistics.init_state(specs.Array((size,), jnp.float32))
    else:
        norm = running_statistics.init_state({k: specs.Array(v, jnp.float32) for k, v in size.items()})
    params = ppo_losses.PPONetworkParams(policy=ppo_net.policy_network.init(key), value=ppo_net.value_network.init(key))
    zeros = jnp.zeros((b, t, action_size))
    data = types.Transition(
        observation=obs,
        action=zeros,
        reward=jnp.ones((b, t)),
        discount=jnp.ones((b, t)),
        next_observation=obs,
        extras={
            "state_extras": {"truncation": jnp.zeros((b, t))},
            "policy_extras": {
                "raw_action": zeros,
                "log_prob": jnp.zeros((b, t)),
                "distribution_params": (zeros, zeros + 1),
            },
        },
    )
    # the constants training hands Brax's train, which passes them on to its loss and optimiser like this
    kw = ppo_kwargs(cfg)
    loss = functools.partial(
        ppo_losses.compute_ppo_loss,
        ppo_network=ppo_net,
        normalize_advantage=True,  # Brax's default
        vf_coefficient=kw["vf_loss_coefficient"],
        **{k: kw[k] for k in ("entropy_cost", "discounting", "reward_scaling", "gae_lambda", "clipping_epsilon")},
        clipping_epsilon_value=kw["clipping_epsilon_value"],
    )
    optimizer = optax.chain(optax.clip_by_global_norm(kw["max_grad_norm"]), optax.adam(kw["learning_rate"]))

    @jax.jit
    def step(params, opt_state, key):
        grads, _ = jax.grad(loss, has_aux=True)(params, norm, data, key)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state

    return step, params, optimizer.init(params)


def multiply_adds(params) -> int:
    """Multiply-adds per sample of one forward pass: the sum of the dense kernels' sizes (in x out)."""
    import jax

    return sum(int(x.size) for path, x in jax.tree_util.tree_leaves_with_path(params) if "kernel" in str(path[-1]))


def build_matmul(rows: int, width: int = 256, chain: int = 16):
    """(jitted f(x, w) -> x after ``chain`` products x @ w, FLOPs per call): the machine's GEMM rate at a
    network layer's shape (weights scaled so the values stay of order one)."""
    import jax
    import jax.numpy as jnp

    @jax.jit
    def f(x, w):
        return jax.lax.fori_loop(0, chain, lambda _, y: y @ w, x)

    key = jax.random.PRNGKey(2)
    x = jax.random.normal(key, (rows, width))
    w = jax.random.normal(jax.random.fold_in(key, 1), (width, width)) / jnp.sqrt(width)
    return f, x, w, 2 * rows * width * width * chain


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--preset", default="paper")
    p.add_argument("--variant", default="tracking_antiswing_rrl")
    p.add_argument("--value-hidden", type=_sizes, nargs="+", default=[(256, 256, 128), (128, 64, 32)])
    p.add_argument("--activations", nargs="+", default=["swish"], choices=_activations())
    p.add_argument("--steps", type=int, default=20, help="minibatch steps per timed turn")
    p.add_argument("--repeats", type=int, default=6, help="turns per variant")
    p.add_argument("--json", type=pathlib.Path, default=None)
    args = p.parse_args(argv)
    if args.steps < 1 or args.repeats < 1:
        print("error: --steps and --repeats must be >= 1", file=sys.stderr)
        return 2
    from crane_mjx.learn.ppo_config import TRAIN_PRESETS

    if args.preset not in TRAIN_PRESETS:
        print(f"error: --preset must be one of {sorted(TRAIN_PRESETS)}, got {args.preset!r}", file=sys.stderr)
        return 2
    import jax
    import numpy as np

    from crane_mjx import files
    from crane_mjx.provenance import environment_info, git_commit

    cfg = TRAIN_PRESETS[args.preset](args.variant)
    steps = {(s, a): build_step(cfg, s, a) for s in args.value_hidden for a in args.activations}
    samples = cfg.ppo.batch_size * cfg.ppo.unroll_length
    matmul, mx, mw, matmul_flops = build_matmul(samples)
    jax.block_until_ready(matmul(mx, mw))
    key = jax.random.PRNGKey(1)
    compile_s, xla_cost = {}, {}
    for variant, (step, params, opt_state) in steps.items():
        t = time.perf_counter()
        compiled = step.lower(params, opt_state, key).compile()  # timed and analysed: one compilation
        jax.block_until_ready(compiled(params, opt_state, key))
        compile_s[variant] = time.perf_counter() - t
        steps[variant] = (compiled, params, opt_state)
        cost = compiled.cost_analysis()  # a list of one dict in older jax
        cost = cost[0] if isinstance(cost, list) else cost
        xla_cost[variant] = {k: float(cost[k]) for k in ("flops", "transcendentals", "bytes accessed") if k in cost}
        hlo = compiled.as_text()  # what the step is made of: fused elementwise kernels and matrix products
        xla_cost[variant].update(fusions=hlo.count(" fusion("), dots=hlo.count(" dot("))
    turns = {variant: [] for variant in steps}
    matmul_turns = []
    for _ in range(args.repeats):
        for variant, (step, params, opt_state) in steps.items():
            t = time.perf_counter()
            for _ in range(args.steps):
                params, opt_state = step(params, opt_state, key)
            jax.block_until_ready(params)
            turns[variant].append((time.perf_counter() - t) / args.steps)
        t = time.perf_counter()
        for _ in range(args.steps):
            mx = matmul(mx, mw)
        jax.block_until_ready(mx)
        matmul_turns.append((time.perf_counter() - t) / args.steps)
    gemm_gflops = matmul_flops / float(np.median(matmul_turns)) / 1e9
    print(f"matrix multiply ({samples} x 256) @ (256 x 256): {gemm_gflops:.1f} GFLOP/s on this machine")
    per_update = cfg.ppo.num_minibatches * cfg.ppo.num_updates_per_batch
    first = float(np.median(turns[next(iter(steps))]))
    rows = []
    for variant, times in turns.items():
        median = float(np.median(times))
        params = steps[variant][1]
        macs = {"policy": multiply_adds(params.policy), "value": multiply_adds(params.value)}
        gflops = 6 * (macs["policy"] + macs["value"]) * samples / median / 1e9
        rows.append(
            {
                "value_hidden": list(variant[0]),
                "activation": variant[1],
                "multiply_adds_per_sample": macs,
                "step_gflops": gflops,
                "step_over_matmul_rate": gflops / gemm_gflops,
                "xla_cost_analysis": xla_cost[variant],  # XLA's own count of the compiled step
                "minibatch_step_ms_median": 1e3 * median,
                "minibatch_step_ms_turns": [1e3 * x for x in times],
                "update_s": median * per_update,
                "ratio_to_first": median / first,
                "first_step_incl_compile_s": compile_s[variant],
            }
        )
        print(
            f"value {'-'.join(map(str, variant[0]))}, {variant[1]}: {1e3 * median:.1f} ms per minibatch step (turns "
            f"{1e3 * min(times):.1f}-{1e3 * max(times):.1f}), {median * per_update:.2f} s per update of "
            f"{per_update} steps, {median / first:.2f}x the first; {macs['policy']:,d} + {macs['value']:,d} "
            f"multiply-adds per sample (policy + value), {gflops:.1f} GFLOP/s = {gflops / gemm_gflops:.2f}x the "
            "matrix multiply's"
        )
    out = {
        "command": "python scripts/update_step_cost.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "preset": args.preset,
        "variant": args.variant,
        "minibatch": {"envs": cfg.ppo.batch_size, "steps": cfg.ppo.unroll_length},
        "minibatch_steps_per_update": per_update,
        "steps_per_turn": args.steps,
        "repeats": args.repeats,
        "results": rows,
        "matmul": {"shape": [samples, 256, 256], "gflops": gemm_gflops, "s_per_call_turns": matmul_turns},
        "git_commit": git_commit(),
        "environment": environment_info(),
        "date": time.strftime("%Y-%m-%d"),
    }
    if args.json is not None:
        files.write_json(args.json, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
