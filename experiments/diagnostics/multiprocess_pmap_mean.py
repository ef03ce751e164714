"""Two JAX processes on this machine, one CPU device each: a pmap, then ``jnp.mean`` of its output (what Brax PPO
does with a training epoch's metrics). With jax 0.9.2 (pmap merged into shard_map) the mean fails in both
processes ("CopyArrays only supports destination device list of the same size as the array device lists");
with ``jax_pmap_shmap_merge`` off, or with jax 0.10.2, both print their means. crane_mjx.train turns the
setting off in a multi-host run where it exists (``crane_mjx._xla.host_local_pmap_outputs``).

    python scripts/diagnostics/multiprocess_pmap_mean.py [--no-merge]     (starts both processes, prints their output)
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys


def worker(pid: int, port: int, no_merge: bool) -> None:
    import jax
    import jax.numpy as jnp

    if no_merge:
        jax.config.update("jax_pmap_shmap_merge", False)
    try:
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    except AttributeError:
        pass
    jax.distributed.initialize(f"localhost:{port}", 2, pid)
    f = jax.pmap(lambda x: (jax.lax.pmean(x, "i"), 2 * x), axis_name="i")
    mean_across, doubled = f(jnp.ones((jax.local_device_count(), 3)) * (pid + 1))
    print(f"process {pid} (jax {jax.__version__}): pmean {mean_across.tolist()}", flush=True)
    print(f"process {pid}: jnp.mean of the pmap output {float(jnp.mean(doubled))}", flush=True)


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        worker(int(sys.argv[2]), int(sys.argv[3]), sys.argv[4] == "1")
        return 0
    no_merge = "--no-merge" in sys.argv[1:]
    with socket.socket() as sock:
        sock.bind(("localhost", 0))
        port = sock.getsockname()[1]
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    procs = [
        subprocess.Popen(
            ["timeout", "120", sys.executable, __file__, "--worker", str(i), str(port), "1" if no_merge else "0"],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        for i in (0, 1)
    ]
    rcs = []
    for i, proc in enumerate(procs):
        out, _ = proc.communicate()
        lines = [ln for ln in out.splitlines() if ln.startswith(("process", "jax.errors", "AttributeError"))]
        print(f"--- process {i}: exit {proc.returncode}", *lines, sep="\n")
        rcs.append(proc.returncode)
    return max(rcs)


if __name__ == "__main__":
    sys.exit(main())
