"""When is each evaluation episode decided (lifted, or ended by a failure)? 256 episodes per checkpoint.

    python experiments/diagnostics/eval_decided_steps.py <run>@<step> [<run>@<step> ...]

Asks whether an evaluation could stop once every episode is decided: a lifted episode's success cannot be
lost (success is sticky), so only the last decided episode bounds such an evaluation."""

import json
import sys

import numpy as np

from crane_mjx.sim import terminations
from crane_mjx.sim.env import CraneLiftEnv
from crane_mjx.study.conditions import eval_env_config, load_policy
from crane_mjx.study.runner import run_episodes

out = {}
for path, which in [(a.split("@")[0], a.split("@")[1]) for a in sys.argv[1:]]:
    pol = load_policy(path, which)
    cfg = eval_env_config(pol, backend="native")
    env = CraneLiftEnv(cfg)
    b = run_episodes(env, 20261214, 256, policy=pol, batch_size=256, progress=False)
    lift = np.asarray(b.lift_step)
    succ = np.asarray(b.success)
    length = np.asarray(b.length)
    cause = np.asarray(b.cause)
    lifted = np.asarray(b.traces["lifted"]).astype(bool)  # (T, B) sticky
    success_step = np.where(lifted.any(0), lifted.argmax(0) + 1, -1)
    decided = np.where(succ, success_step, length)
    names = list(terminations.TERMS)
    fail_causes = {n: int(((~succ) & (cause == i)).sum()) for i, n in enumerate(names)}
    r = dict(
        success=float(succ.mean()),
        decided_max=int(decided.max()),
        decided_mean=float(decided.mean()),
        decided_q=[int(np.quantile(decided, q)) for q in (0.5, 0.9, 0.99)],
        success_step_max=int(success_step[succ].max()),
        success_step_q=[int(np.quantile(success_step[succ], q)) for q in (0.5, 0.9, 0.99)],
        fail_causes=fail_causes,
        fail_lengths=sorted(int(x) for x in length[~succ]),
    )
    print(path, which, json.dumps(r), flush=True)
