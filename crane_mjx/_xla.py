"""XLA / JAX process settings applied before JAX initialises.

Why: with jax >= 0.7, XLA's CPU fusion emitters make the compile time of MuJoCo MJX's deep
kinematic chains grow exponentially with depth (google-deepmind/mujoco#2957, jax-ml/jax#33761):
one ``jit(mjx.kinematics)`` of this 13-body crane took 66-74 s instead of ~1 ms.  Turning the
emitters off fixes it (docs/performance.md).

A user's own choice wins: if ``XLA_FLAGS`` already names ``xla_cpu_use_fusion_emitters`` we leave it
alone; otherwise we append our flag to whatever the user set.
"""

from __future__ import annotations

import os
import pathlib
import sys

FUSION_FLAG = "--xla_cpu_use_fusion_emitters=false"
# CPU: split the host into this many XLA devices (data-parallel training over them, crane_mjx.train
# --host-devices); read before JAX starts, like every XLA flag
HOST_DEVICES_ENV = "CRANE_MJX_HOST_DEVICES"
HOST_DEVICES_FLAG = "--xla_force_host_platform_device_count"


# XLA in jaxlib >= 0.11 no longer knows the flag and aborts the process on it ("Unknown flag in
# XLA_FLAGS", seen on the GPU machine's jaxlib 0.11.2), so it is only set for the releases that have it.
FLAG_LAST_JAXLIB = (0, 10)

# GPU: float32 matrix products in float32.  JAX's default precision lets Ampere and later cards (A100, H100,
# H200) multiply float32 matrices in TF32, a 10-bit mantissa, in MJX's physics (mass matrix, constraint
# Jacobians, solver) and in the PPO networks alike; MuJoCo Playground sets "highest" for that reason, after RL
# runs that collapsed on Ampere cards and learned on older ones (google-deepmind/mujoco_playground#86).  On a
# CPU float32 products are float32 anyway.  A value of the user's own (JAX_DEFAULT_MATMUL_PRECISION=default
# for TF32) wins.
MATMUL_PRECISION_ENV = "JAX_DEFAULT_MATMUL_PRECISION"
MATMUL_PRECISION = "highest"


def _jaxlib_version() -> tuple[int, ...] | None:
    from importlib import metadata

    try:
        raw = metadata.version("jaxlib")
    except metadata.PackageNotFoundError:
        return None
    parts = []
    for piece in raw.split(".")[:2]:
        digits = "".join(ch for ch in piece if ch.isdigit())
        parts.append(int(digits or 0))
    return tuple(parts)


def fusion_flag_supported() -> bool:
    version = _jaxlib_version()
    return version is not None and version <= FLAG_LAST_JAXLIB


def configure() -> None:
    # XLA's C++ warnings: every executable loaded from the persistent compilation cache logs "Assume version
    # compatibility. PjRt-IFRT does not track XLA executable versions." (jaxlib 0.9), the only C++ warning
    # the project's commands printed on CPU; errors still print.  A value of the user's own
    # (TF_CPP_MIN_LOG_LEVEL=0 shows everything) wins.
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_use_fusion_emitters" not in flags and fusion_flag_supported():
        os.environ["XLA_FLAGS"] = (flags + " " + FUSION_FLAG).strip()
    if MATMUL_PRECISION_ENV not in os.environ:
        os.environ[MATMUL_PRECISION_ENV] = MATMUL_PRECISION  # read when JAX is imported, in subprocesses too
        if "jax" in sys.modules:  # imported first: its config was read already (a trace-time setting, still in time)
            import jax

            jax.config.update("jax_default_matmul_precision", MATMUL_PRECISION)
    host_devices = os.environ.get(HOST_DEVICES_ENV, "").strip()
    if host_devices.isdigit() and int(host_devices) > 1:
        _set_host_device_flag(int(host_devices))
    if "jax" in sys.modules:
        # JAX was imported first; the flag only takes effect if its backend is not yet initialised.
        try:
            import jax._src.xla_bridge as xb

            if xb.backends_are_initialized():
                import warnings

                warnings.warn(
                    "crane_mjx imported after JAX initialised its backends: XLA_FLAGS "
                    f"({FUSION_FLAG}) cannot take effect; MJX compiles may be very slow on CPU.",
                    stacklevel=3,
                )
        except Exception:  # pragma: no cover - private API may move
            pass


def _set_host_device_flag(n: int) -> None:
    flags = " ".join(f for f in os.environ.get("XLA_FLAGS", "").split() if not f.startswith(HOST_DEVICES_FLAG))
    os.environ["XLA_FLAGS"] = (flags + f" {HOST_DEVICES_FLAG}={n}").strip()


def backends_initialized() -> bool:
    if "jax" not in sys.modules:
        return False
    try:
        import jax._src.xla_bridge as xb

        return bool(xb.backends_are_initialized())
    except Exception:  # pragma: no cover - private API may move
        return False


def host_local_pmap_outputs() -> bool:
    """Multi-process runs: make ``pmap`` return host-local arrays as it did before jax 0.9 merged it into
    ``shard_map``. With the merge (jax 0.9.2, two processes on gloo) Brax's ``jnp.mean`` of a training epoch's
    metrics fails: "CopyArrays only supports destination device list of the same size as the array device
    lists" (a pmap and a jnp.mean of its output in two processes reproduce it; with jax 0.10.2 the same
    script works and the setting no longer exists). True if the setting exists here and was turned off."""
    import warnings

    import jax

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            jax.config.update("jax_pmap_shmap_merge", False)
    except (AttributeError, KeyError, ValueError):  # pragma: no cover - a JAX without the setting
        return False
    return True


def request_host_devices(n: int) -> None:
    """Split the CPU into ``n`` XLA devices for this process; must come before JAX starts its backends.

    Raises RuntimeError if JAX already runs with another count (XLA reads its flags once)."""
    if backends_initialized():
        import jax

        if jax.devices()[0].platform == "cpu" and jax.local_device_count() != n:
            raise RuntimeError(
                f"JAX already started with {jax.local_device_count()} CPU device(s); set "
                f"{HOST_DEVICES_ENV}={n} before the program starts"
            )
        return
    os.environ[HOST_DEVICES_ENV] = str(n)
    _set_host_device_flag(n)


def enable_compilation_cache(path: str | os.PathLike | None = None) -> str:
    """Turn on JAX's persistent compilation cache (default: ``$CRANE_MJX_CACHE`` or ~/.cache)."""
    import jax

    path = path or os.environ.get("CRANE_MJX_CACHE") or pathlib.Path.home() / ".cache" / "crane_mjx_jax"
    path = str(path)
    os.makedirs(path, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path


# jax.monitoring events (the same names in jax 0.9 and 0.11): one lowering per jit cache miss (trace +
# lower to MLIR, counted whether or not the persistent cache then spares the XLA compile), and the seconds
# XLA spends compiling what the persistent cache did not hold.
LOWERING_EVENT = "/jax/core/compile/jaxpr_to_mlir_module_duration"
BACKEND_COMPILE_EVENT = "/jax/core/compile/backend_compile_duration"


class CompilationCounter:
    """Counts this process's JAX compilations from the moment it is made (process-wide, all threads).

    Why: a training loop that recompiles between evaluations (a shape or a Python constant changing from one
    epoch to the next) costs minutes per evaluation on CPU and shows up nowhere else; train.py logs the
    count per evaluation and the smoke test asserts that it falls to zero once every program exists.
    """

    def __init__(self):
        import jax.monitoring

        self.lowerings = 0
        self.backend_compile_s = 0.0
        jax.monitoring.register_event_duration_secs_listener(self._on_event)

    def _on_event(self, event: str, duration_secs: float, **_) -> None:
        if event == LOWERING_EVENT:
            self.lowerings += 1
        elif event == BACKEND_COMPILE_EVENT:
            self.backend_compile_s += duration_secs
