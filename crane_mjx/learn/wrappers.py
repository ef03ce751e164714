"""Brax-training wrapper with a *true* auto-reset.

Brax's (and MuJoCo Playground's) ``AutoResetWrapper`` restores a cached first state when an episode
ends; for this task that would freeze every env's container pose, reference and domain-randomised
parameters for the whole training.  ``ResamplingAutoReset`` instead calls ``env.reset`` with a fresh
key, so every episode is a new draw.

Cost: ``env.reset`` (60 IK iterations, the reference, the randomisation) is a long chain of small
sequential ops (on 2 CPU cores 0.72x a step's time at batch 128, ``crane_mjx.bench``; on a GPU
latency-bound whatever the batch), too long to compute at every step and select where ``done``.  So each
env keeps one *pooled* next-episode start, drawn ahead: an env that finishes takes
its pooled start, which is then spent; the pool is redrawn (all spent entries at once, under
``lax.cond``) only on a step where an env with a spent entry finishes, i.e. about once per episode
length instead of at every step.  Every episode still gets its own fresh draw.  (Under an outer
``vmap`` the cond would become a select and the reset would run every step again: correct, not fast.)

The evaluation env (``FixedEpisodes``) needs no restarts: Brax's evaluator counts each env's first
episode only.  There an env whose episode has ended stays frozen at its last state, so the evaluation
program holds neither the pool nor the reset inside its step, the largest part of its compile time.

It also provides what Brax PPO reads from ``state.info``: ``truncation`` (time limit, for bootstrapping)
and ``steps``.  Use ``wrap_for_brax_training`` as ``ppo.train(..., wrap_env_fn=wrap_for_brax_training)``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from crane_mjx.learn.ppo_config import NetworkConfig
from crane_mjx.sim.env import EPISODE_PARAM_FEATURES, METRIC_KEYS, PRIVILEGED_FEATURES, CraneLiftEnv, State
from crane_mjx.sim.observations import LAYOUT, OBS_SIZE
from crane_mjx.sim.terminations import FAILURES


class ResamplingAutoReset:
    """Vmapped env whose finished episodes restart from ``env.reset(new_key)``.

    ``fixed_reset_seed`` (evaluation only, ``FixedEpisodes``): reset ignores its keys and starts the same
    episodes every time, and a finished episode does not restart: the env stays at its last state."""

    def __init__(
        self,
        env: CraneLiftEnv,
        network: NetworkConfig | None = None,
        fixed_reset_seed: int | None = None,
        burn_in_steps_per_env: int = 0,
    ):
        self.env = env
        self.network = network or NetworkConfig()
        self.fixed_reset_seed = fixed_reset_seed
        self.restarts = fixed_reset_seed is None
        # PPOConfig.critic_burn_in_steps (training envs only): each env's control steps from this wrapper's
        # reset during which the gated policy's gate reads 0 everywhere
        if burn_in_steps_per_env and not (self.restarts and self.network.gate_policy):
            raise ValueError("a critic burn-in needs a training env (no fixed_reset_seed) and gate_policy")
        self.burn_in_steps_per_env = burn_in_steps_per_env
        # one wrapper step = residual.hold_steps control steps with the same action (Brax's action_repeat)
        self.action_repeat = env.cfg.residual.hold_steps
        self._reset = jax.vmap(env.reset)
        self._step = jax.vmap(env.step)
        self._residual_active = jax.vmap(env.residual_active_next)

    @property
    def observation_size(self):
        return observation_size(self.network)

    def _observe(self, state: State) -> State:
        """Plain observation, or Brax's dict form: the policy reads 'state' (the paper's 78 values), a
        value function of its own input 'privileged_state' (``critic_observation``), a gated policy
        'residual_active' (1 where the env's next step applies the residual)."""
        net = self.network
        if not net.dict_observation:
            return state
        obs = {"state": state.obs}
        if net.critic_input:
            obs["privileged_state"] = critic_observation(self.env, net, state)
        if net.gate_policy:
            active = self._residual_active(state.task)
            if self.burn_in_steps_per_env:
                active = active & (state.info["burn_in_left"] <= 0)
            obs["residual_active"] = active.astype(jnp.float32)[:, None]
        return state.replace(obs=obs)

    @property
    def action_size(self) -> int:
        return self.env.action_size

    @property
    def backend(self) -> str:
        """The physics engine of the wrapped env (``mjx`` or ``native``)."""
        return self.env.cfg.backend

    @property
    def unwrapped(self) -> CraneLiftEnv:
        return self.env

    def reset(self, rng: jax.Array) -> State:
        """rng: (num_envs, 2) keys, one per env (ignored with ``fixed_reset_seed``)."""
        if self.fixed_reset_seed is not None:
            rng = jax.random.split(jax.random.PRNGKey(self.fixed_reset_seed), rng.shape[0])
        keys = jax.vmap(lambda k: jax.random.split(k, 3))(rng)
        n = rng.shape[0]
        if self.restarts:
            # the episodes and the pool of next starts in one batched reset: one copy of the reset in the
            # compiled program instead of two
            both = self._reset(jnp.concatenate([keys[:, 0], keys[:, 1]]))
            state, pool = (jax.tree.map(lambda x, s=s: x[s], both) for s in (slice(0, n), slice(n, 2 * n)))
        else:
            state = self._reset(keys[:, 0])
        episode_metrics = {"sum_reward": jnp.zeros(n), "length": jnp.zeros(n)}
        episode_metrics.update({k: jnp.zeros(n) for k in state.metrics})
        info = {
            "rng": keys[:, 2],
            "truncation": jnp.zeros(n),
            "steps": jnp.zeros(n),
            "episode_done": jnp.zeros(n),
            "episode_metrics": episode_metrics,
        }
        if self.restarts:
            info.update(next_start=_start(pool), next_start_fresh=jnp.ones(n))
        if self.burn_in_steps_per_env:
            info["burn_in_left"] = jnp.full(n, self.burn_in_steps_per_env, jnp.float32)
        return self._observe(state.replace(info=info, done=state.done.astype(jnp.float32)))

    def step(self, state: State, action: jax.Array) -> State:
        info = state.info
        plain_obs = state.obs["state"] if self.network.dict_observation else state.obs
        plain = state.replace(info={}, obs=plain_obs)
        stepped, substeps = self._repeat_step(plain, action)
        done = stepped.done.astype(bool)
        ended = info["episode_done"] > 0  # the episode ended on the step before this one
        keys = jax.vmap(jax.random.split)(info["rng"])
        if self.restarts:
            pool, fresh = self._refilled_pool(info, done, keys[:, 1])
            start = _where(done, pool, _start(stepped))
        else:
            stepped, done = _frozen_after_its_end(stepped, done, ended)
            start = _where(ended, _start(plain), _start(stepped))
        new_info = {
            "rng": keys[:, 0],
            "truncation": _truncation(stepped, done),
            # steps of the current episode, kept at its length on the done step (Brax's EvalWrapper reads the
            # episode length there) and restarted on the step after
            "steps": jnp.where(ended, 0.0, info["steps"]) + substeps,
            "episode_done": done.astype(jnp.float32),
            "episode_metrics": _episode_sums(info["episode_metrics"], info["episode_done"], stepped, substeps),
        }
        if self.restarts:
            new_info.update(next_start=pool, next_start_fresh=jnp.where(done, 0.0, fresh))
        if self.burn_in_steps_per_env:
            new_info["burn_in_left"] = jnp.maximum(info["burn_in_left"] - substeps, 0.0)
        return self._observe(
            stepped.replace(
                data=start["data"], task=start["task"], obs=start["obs"], done=done.astype(jnp.float32), info=new_info
            )
        )

    def _refilled_pool(self, info: dict, done: jax.Array, key: jax.Array) -> tuple[dict, jax.Array]:
        """The pool of next-episode starts, its spent entries redrawn (one batched ``env.reset`` under
        ``lax.cond``) only on a step where an env with a spent entry has just finished; and which entries are
        fresh."""
        spent = info["next_start_fresh"] < 0.5
        refill = jnp.any(done & spent)
        pool = jax.lax.cond(
            refill, lambda p: _where(spent, _start(self._reset(key)), p), lambda p: p, info["next_start"]
        )
        return pool, jnp.where(refill, 1.0, info["next_start_fresh"])

    def _repeat_step(self, state: State, action: jax.Array) -> tuple[State, jax.Array]:
        """``action_repeat`` control steps with one action: (state, control steps taken per env).

        The reward and every metric are summed over the substeps, so episode sums are the same sums over
        control steps as without repeat; an env that finishes inside stays frozen at its done state."""
        if self.action_repeat == 1:
            return self._step(state, action), jnp.ones(action.shape[0])

        def substep(carry, _):
            current, alive, reward, metrics = carry
            nxt = self._step(current, action)
            nxt = nxt.replace(done=nxt.done.astype(jnp.float32))  # the carry's dtype
            reward = reward + alive * nxt.reward
            metrics = {k: metrics[k] + alive * v for k, v in nxt.metrics.items()}
            current = _where(alive > 0, nxt, current)
            return (current, alive * (1.0 - nxt.done), reward, metrics), alive

        n = action.shape[0]
        # the env's own metric keys (Brax's EvalWrapper adds 'reward' to the incoming state's)
        zero_metrics = {k: jnp.zeros(n) for k in METRIC_KEYS}
        state = state.replace(metrics=zero_metrics)
        (final, _, reward, metrics), alive = jax.lax.scan(
            substep, (state, jnp.ones(n), jnp.zeros(n), zero_metrics), None, length=self.action_repeat
        )
        return final.replace(reward=reward, metrics=metrics), jnp.sum(alive, axis=0)


class FixedEpisodes:
    """``ppo.train(eval_env=FixedEpisodes(env))``: every evaluation runs the same episodes.

    Brax's Evaluator draws new reset keys at each evaluation, so its success rates at two steps compare
    different episodes (64 episodes: +-5 % binomial noise each, enough to read a random draw as a trend).
    With fixed episodes each evaluation is paired with the first one, i.e. with the nominal controller
    (the residual starts at zero), and with every other run evaluated on the same seed."""

    def __init__(self, env: CraneLiftEnv, seed: int):
        self.env = env
        self.seed = seed


def critic_observation(env: CraneLiftEnv, net: NetworkConfig, state: State) -> jax.Array:
    """The value network's own input (batched states): the policy's 78 values (without the previous action,
    71, with ``critic_without_previous_action``), then env.PRIVILEGED_FEATURES (``privileged_critic``), then
    env.EPISODE_PARAM_FEATURES (``critic_episode_params``)."""
    start, end = LAYOUT["prev_action"]
    assert end == OBS_SIZE  # the slot is the observation's last: dropping it keeps the rest in place
    parts = [state.obs[..., :start] if net.critic_without_previous_action else state.obs]
    if net.privileged_critic:
        parts.append(jax.vmap(env.privileged_observation)(state.data, state.task))
    if net.critic_episode_params:
        parts.append(jax.vmap(env.episode_param_observation)(state.task))
    return jnp.concatenate(parts, axis=-1)


def observation_size(network: NetworkConfig | None = None):
    """What Brax's networks are built for: 78, or a dict {'state': (78,), 'privileged_state': (78 - 7
    (without the previous action) + 10 (privileged critic) + 23 (episode parameters),), 'residual_active': (1,)
    (gated policy)}."""
    net = network or NetworkConfig()
    if not net.dict_observation:
        return OBS_SIZE
    size = {"state": (OBS_SIZE,)}
    if net.critic_input:
        start, end = LAYOUT["prev_action"]
        extra = len(PRIVILEGED_FEATURES) * net.privileged_critic
        extra += len(EPISODE_PARAM_FEATURES) * net.critic_episode_params
        extra -= (end - start) * net.critic_without_previous_action
        size["privileged_state"] = (OBS_SIZE + extra,)
    if net.gate_policy:
        size["residual_active"] = (1,)
    return size


def _frozen_after_its_end(stepped: State, done: jax.Array, ended: jax.Array) -> tuple[State, jax.Array]:
    """Evaluation: an episode that ended on an earlier step (``ended``) contributes zero reward and metrics and
    stays done (Brax's evaluator multiplies them by 0, but a further step of a failed state could give NaN, and
    NaN * 0 stays NaN); the caller keeps its last state."""
    stepped = stepped.replace(
        reward=jnp.where(ended, 0.0, stepped.reward),
        metrics={k: jnp.where(ended, 0.0, v) for k, v in stepped.metrics.items()},
    )
    return stepped, done | ended


def _truncation(stepped: State, done: jax.Array) -> jax.Array:
    """1 where the episode ended by the time limit alone: PPO bootstraps the value there."""
    return jnp.where(done, stepped.metrics["termination/time_limit"] * (1.0 - _any_failure(stepped)), 0.0)


def _episode_sums(prev: dict, episode_done: jax.Array, stepped: State, substeps: jax.Array) -> dict:
    """Running sums over the current episode, restarted after a done, as Brax's EpisodeWrapper keeps them."""
    keep = 1.0 - episode_done
    sums = {"sum_reward": prev["sum_reward"] * keep + stepped.reward, "length": prev["length"] * keep + substeps}
    sums.update({k: prev[k] * keep + v for k, v in stepped.metrics.items()})
    return sums


def _start(state: State) -> dict:
    """The part of a state that a new episode replaces."""
    return {"data": state.data, "task": state.task, "obs": state.obs}


def _where(mask, new, old):
    """Per-env select of two pytrees with a leading batch axis."""

    def pick(a, b):
        m = jnp.reshape(mask, mask.shape + (1,) * (a.ndim - mask.ndim))
        return jnp.where(m, a, b)

    return jax.tree.map(pick, new, old)


def _any_failure(state: State) -> jax.Array:
    flags = jnp.stack([state.metrics[f"termination/{k}"] for k in FAILURES], axis=-1)
    return jnp.max(flags, axis=-1)


def wrap_for_brax_training(
    env: CraneLiftEnv,
    episode_length: int | None = None,
    action_repeat: int = 1,
    randomization_fn=None,
    network: NetworkConfig | None = None,
    burn_in_steps_per_env: int = 0,
) -> ResamplingAutoReset:
    """``wrap_env_fn`` for ``brax.training.agents.ppo.train``.

    The episode length is the env's own time limit (``termination.episode_steps``); Brax's argument must
    match it.  Domain randomisation is the env's (per reset), so Brax's ``randomization_fn`` must be None.
    ``burn_in_steps_per_env`` (``PPOConfig.critic_burn_in_steps`` over the envs) applies to the training env only
    (the evaluation env, a ``FixedEpisodes``, runs the policy as it is).
    """
    fixed_seed = None
    if isinstance(env, FixedEpisodes):
        env, fixed_seed = env.env, env.seed
    if randomization_fn is not None:
        raise ValueError("crane_mjx randomises at every reset inside the env; pass randomization_fn=None")
    if action_repeat != env.cfg.residual.hold_steps:
        raise ValueError(
            f"action_repeat ({action_repeat}) must equal the env's residual.hold_steps "
            f"({env.cfg.residual.hold_steps}); train.py passes it"
        )
    if episode_length is not None and episode_length != env.cfg.termination.episode_steps:
        raise ValueError(
            f"episode_length {episode_length} != env termination.episode_steps {env.cfg.termination.episode_steps}"
        )
    burn_in = burn_in_steps_per_env if fixed_seed is None else 0
    return ResamplingAutoReset(env, network=network, fixed_reset_seed=fixed_seed, burn_in_steps_per_env=burn_in)
