"""The model perturbed in its last digits: a way for the suite to show it is not tuned to one CPU.

Two machines round the same float64 operations differently (another BLAS kernel, another order of
a reduction, fused multiply-adds): the results of a long closed-loop run differ in their last
digits, and a solver that picks one vertex of a degenerate LP may pick another.  A test that
asserts behaviour (a verdict, a settling time within one control step, an error within a stated
relative tolerance) should hold just as well for a model whose masses, inertias and stiffnesses
are changed by ``rel`` (1e-12 relative is some thousands of float64 roundings): a test that only
passes for the exact bits of one machine fails here on every machine.

:func:`perturbed_overrides` gives the env option ``model_overrides`` of such a model;
:data:`PERTURBATIONS` is what the sensitive tests are parametrized over (0: the model itself).
"""

import dataclasses

from scole_gym.physics.parameters import LabParameters, OrbitParameters

#: relative perturbations of the plant the sensitive tests run at (0: the nominal model)
PERTURBATIONS = (0.0, 1e-12)

#: the parameters scaled: the plant's masses, inertias and stiffnesses (not its geometry, its
#: actuator limits or its discretization, which a rounding difference does not change)
PLANT_FIELDS = ("shuttle_mass", "shuttle_inertia", "mast_mass_per_length", "mast_ei_x", "mast_ei_y", "mast_gj",
                "mast_torsional_inertia_per_length", "reflector_mass", "reflector_inertia")

_CLASSES = {"orbit": OrbitParameters, "lab": LabParameters}


def perturbed_overrides(config, rel):
    """``model_overrides`` (a dict of plain floats and lists) scaling every field of
    :data:`PLANT_FIELDS` of ``config``'s default parameters by ``1 + rel``, alternately
    ``1 - rel``; ``None`` for ``rel == 0``."""
    if rel == 0:
        return None
    params = _CLASSES[config]()
    out = {}
    for i, name in enumerate(PLANT_FIELDS):
        value = getattr(params, name)
        factor = 1.0 + (rel if i % 2 == 0 else -rel)
        out[name] = (value * factor).tolist() if hasattr(value, "tolist") else float(value) * factor
    return out


def perturbed_kwargs(config, env_kwargs, rel):
    """``env_kwargs`` with :func:`perturbed_overrides` merged into its ``model_overrides``."""
    ov = perturbed_overrides(config, rel)
    if ov is None:
        return dict(env_kwargs)
    return {**env_kwargs, "model_overrides": {**dict(env_kwargs.get("model_overrides") or {}), **ov}}


def _check_fields():
    for cls in _CLASSES.values():
        names = {f.name for f in dataclasses.fields(cls)}
        missing = set(PLANT_FIELDS) - names
        assert not missing, (cls.__name__, missing)


_check_fields()
