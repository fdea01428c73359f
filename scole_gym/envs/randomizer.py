"""Domain randomization of the slew task: the structural variants and each episode's draw.

The variants (``randomize`` keys ``stiffness``, ``damping``, ``mass``, ``n_variants``,
``variant_seed``) are built once per task from a generator of their own, seeded by
``variant_seed`` (default 0) and not drawn from an episode's generator: the same options give
the same structures in every env (single or batched) and process, whatever seeds the resets are
given, so that a reset seed gives the same episode whenever it is given.  Each reset then picks
one of them, or the nominal structure, from its episode's generator (:func:`pick_variant`); the
initial state's spread (``randomize["initial"]``) is drawn by
:meth:`SlewProblem.initial_state <scole_gym.envs.problem.SlewProblem.initial_state>`.
"""

from __future__ import annotations

import numpy as np

from ..physics import make_model

RANDOMIZE_KEYS = ("stiffness", "damping", "mass", "initial", "n_variants", "variant_seed")
VARIANT_STREAM = 0x5C01E  # the structural variants' generator: a stream apart from any reset seed's


def variant_models(opts, nominal_model):
    """``(models, n_draws)`` for validated options: the randomized structures (a list, empty
    where only the initial state is randomized) and the number of choices each reset draws
    from (the nominal and the variants; 1 without randomization)."""
    rnd = opts.randomize
    if not rnd:
        return [], 1
    rng = np.random.default_rng(np.random.SeedSequence(int(rnd.get("variant_seed", 0)), spawn_key=(VARIANT_STREAM,)))
    n_var = int(rnd.get("n_variants", 4))
    if not any(rnd.get(key, 0.0) for key in ("stiffness", "damping", "mass")):
        # only the initial state is randomized: the variants would all be the nominal
        # structure, so none is built; the reset still makes the draw (same streams)
        return [], n_var + 1
    base = nominal_model.params
    models = []
    for _ in range(n_var):
        ov = dict(opts.model_overrides or {})
        s = rnd.get("stiffness", 0.0)
        if s:
            f = 1.0 + s * rng.uniform(-1, 1, 3)
            ov.update(mast_ei_x=base.mast_ei_x * f[0], mast_ei_y=base.mast_ei_y * f[1], mast_gj=base.mast_gj * f[2])
        d = rnd.get("damping", 0.0)
        if d:
            ov["damping_ratio"] = base.damping_ratio * (1.0 + d * rng.uniform(-1, 1))
        mm = rnd.get("mass", 0.0)
        if mm:
            f = 1.0 + mm * rng.uniform(-1, 1, 2)
            ov.update(reflector_mass=base.reflector_mass * f[0], mast_mass_per_length=base.mast_mass_per_length * f[1])
        # its modes matched to the nominal's (signs, and order where frequencies cross): a modal
        # coordinate of the variant means the motion it means on the nominal model, which the
        # controllers are designed on
        models.append(make_model(opts.config, n_modes=int(opts.n_modes), align_modes_to=nominal_model, **ov))
    return models, n_var + 1


def pick_variant(rng, n_draws, n_structures):
    """The structure an episode runs (0: the nominal), drawn from its generator ``rng`` among
    ``n_draws`` choices; 0 where the task has one structure (the draw is still made, so that the
    episode's later draws do not depend on whether variants were built)."""
    v = int(rng.integers(n_draws)) if n_draws > 1 else 0
    return v if n_structures > 1 else 0
