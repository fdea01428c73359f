"""Gymnasium environments: ``scole_gym/OrbitSlew-v0`` and ``scole_gym/LabSlew-v0``."""

from .slew import LabSlewEnv, OrbitSlewEnv, SCOLESlewEnv
from .vector import LabSlewVectorEnv, OrbitSlewVectorEnv, SCOLESlewVectorEnv

__all__ = ["LabSlewEnv", "LabSlewVectorEnv", "OrbitSlewEnv", "OrbitSlewVectorEnv", "SCOLESlewEnv", "SCOLESlewVectorEnv", "register_envs"]

ENV_IDS = ("scole_gym/OrbitSlew-v0", "scole_gym/LabSlew-v0")


def register_envs():
    """Register the environments with Gymnasium (done on ``import scole_gym``)."""
    from gymnasium.envs.registration import register, registry

    for env_id, name in zip(ENV_IDS, ("OrbitSlew", "LabSlew")):
        if env_id not in registry:
            register(
                id=env_id,
                entry_point=f"scole_gym.envs:{name}Env",
                vector_entry_point=f"scole_gym.envs:{name}VectorEnv",
            )
