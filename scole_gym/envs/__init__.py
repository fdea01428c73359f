"""Gymnasium environments: ``scole_gym/OrbitSlew-v0`` and ``scole_gym/LabSlew-v0``."""

from .slew import LabSlewEnv, OrbitSlewEnv, SCOLESlewEnv
from .vector import LabSlewVectorEnv, OrbitSlewVectorEnv, SCOLESlewVectorEnv

__all__ = [
    "ENV_ALIASES", "ENV_IDS", "LabSlewEnv", "LabSlewVectorEnv", "OrbitSlewEnv", "OrbitSlewVectorEnv", "SCOLESlewEnv",
    "SCOLESlewVectorEnv", "register_envs", "resolve_env_id",
]

#: the ids :func:`register_envs` registers
ENV_IDS = ("scole_gym/OrbitSlew-v0", "scole_gym/LabSlew-v0")
#: short names :func:`resolve_env_id` accepts for the registered ids
ENV_ALIASES = {"orbit": "scole_gym/OrbitSlew-v0", "lab": "scole_gym/LabSlew-v0"}


def resolve_env_id(env_id, where=None):
    """The registered id for ``env_id``: an id, its bare name (``OrbitSlew-v0``), ``orbit`` /
    ``lab``, or the ``scole_gym:`` form that names the module to import; else ``ValueError``
    listing the allowed names (prefixed by ``where`` and a colon: what gave it, ``--env`` or a
    file's key), the one resolution of every command line and file."""
    if isinstance(env_id, str):
        key = env_id.split(":", 1)[1] if env_id.startswith("scole_gym:") else env_id
        if key in ENV_ALIASES:
            return ENV_ALIASES[key]
        if key in ENV_IDS:
            return key
        if "scole_gym/" + key in ENV_IDS:
            return "scole_gym/" + key
    from ..validation import fail

    fail("env_id", env_id, sorted(ENV_ALIASES) + list(ENV_IDS) + [i.split("/", 1)[1] for i in ENV_IDS], where)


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
