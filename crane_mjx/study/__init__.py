"""Running controllers and measuring them: batched episodes, the paper's metrics, evaluation of one
configuration, the whole study (sweep), its tables and figures, the rollout CLI and the throughput
benchmark."""
