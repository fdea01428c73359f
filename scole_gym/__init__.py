"""scole-gym: Gymnasium environments for the NASA SCOLE slew-and-point problem."""

from .physics import make_model

__version__ = "0.1.0"
__all__ = ["make_model", "__version__"]
