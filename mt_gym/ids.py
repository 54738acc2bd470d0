"""The registered env ids, spelled once: every module that names an env imports them from here.

A bottom-layer module (standard library only), so that the plant-free layers (the benchmark,
the RL stack, the speed bench, the JAX port) and the registration in :mod:`mt_gym` share
the same strings without importing gymnasium.
"""

from __future__ import annotations

from typing import Any

__all__ = ["ENV_ID", "RANDOMIZED_ENV_ID", "ENV_IDS"]

#: The paper's regulation task.
ENV_ID = "AgonistAntagonist-v0"
#: A smooth random target ``xd(t)``.
TRACKING_ENV_ID = "AgonistAntagonistTracking-v0"
#: Plant parameters drawn per episode.
RANDOMIZED_ENV_ID = "AgonistAntagonistRandomized-v0"

#: Registered ids and their keyword arguments (mappings, as YAML files would give them).
ENV_IDS: dict[str, dict[str, Any]] = {
    ENV_ID: {},
    # |r| <= 40 mm within 0.1-0.5 Hz; starts within 50 mm of the moving target
    TRACKING_ENV_ID: {"reference": {"kind": "random"}, "reset_error": 0.05},
    # mass, viscosity, F0M, time constants and LsT per episode (ParameterRandomization())
    RANDOMIZED_ENV_ID: {"randomization": True},
}
