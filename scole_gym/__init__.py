"""scole-gym: Gymnasium environments for the NASA SCOLE slew-and-point problem.

``import scole_gym`` registers ``scole_gym/OrbitSlew-v0`` and ``scole_gym/LabSlew-v0``.
"""

from .physics import make_model

__version__ = "0.1.0"


def _register():
    try:
        import gymnasium  # noqa: F401
    except ImportError:  # the physics core works without gymnasium
        return
    from .envs import register_envs

    register_envs()


_register()

__all__ = ["make_model", "__version__"]
