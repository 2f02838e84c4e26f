"""habitat-lab 0.3 (Habitat 3.0) adapter: ObjectNav on HM3D v1 (the paper's), HM3D v2, HSSD or MP3D behind our ``NavEnv`` API.

``config`` and ``mapping`` are pure Python (no habitat needed); ``env.HabitatNavEnv`` imports
habitat-lab and habitat-sim when constructed; ``agent.HabitatAgentWrapper`` runs our agents in
habitat-lab's ``Benchmark``. Install: see ``env.HABITAT_INSTALL_HINT`` and docs/backends.md.
"""

from imaginenav.envs.habitat.config import HabitatEnvConfig, build_overrides, extra_sensor_specs

__all__ = ["HabitatEnvConfig", "build_overrides", "extra_sensor_specs", "HabitatNavEnv", "HabitatAgentWrapper"]


def __getattr__(name: str):
    # Lazy, so `import imaginenav.envs.habitat` stays light.
    if name == "HabitatNavEnv":
        from imaginenav.envs.habitat.env import HabitatNavEnv

        return HabitatNavEnv
    if name == "HabitatAgentWrapper":
        from imaginenav.envs.habitat.agent import HabitatAgentWrapper

        return HabitatAgentWrapper
    raise AttributeError(f"module 'imaginenav.envs.habitat' has no attribute {name!r}")
