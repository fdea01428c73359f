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


def structural_spec(opts):
    """The structural randomization of validated options: ``randomize`` (its structural keys and
    ``"initial"``, which :func:`variant_models` ignores), or the challenge ``"structure"``'s (the
    two cannot both give structural keys: :class:`~scole_gym.envs.options.TaskOptions`); None
    without either."""
    ch = opts.challenge
    if ch is not None and "structure" in ch:
        return ch["structure"]
    return opts.randomize


def variant_models(opts, nominal_model, rnd=None):
    """``(models, n_draws)`` for validated options: the randomized structures (a list, empty
    where only the initial state is randomized) and the number of choices each reset draws
    from (the nominal and the variants; 1 without randomization).  ``rnd``: the structural
    spread, a dict of ``randomize``'s keys (default :func:`structural_spec`'s)."""
    if rnd is None:
        rnd = structural_spec(opts)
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


def drift_segments(n_steps, drift_steps):
    """The chain of a stiffness drift over a record of ``n_steps`` control steps (T = n_steps dt)
    in ``drift_steps`` segments of equal length (to a step; at most one per step): ``(starts,
    mids)``, the first step of each segment (``starts[0] = 0``, increasing) and its midpoint's
    time over T, at which the segment's structure has the drift's stiffness factor
    ``1 + drift * t / T`` (the midpoint rule: the piecewise constant stiffness's error in the
    accumulated phase of a mode falls as the square of the segment length)."""
    n = max(1, min(int(drift_steps), int(n_steps)))
    edges = np.array([(j * int(n_steps)) // n for j in range(n + 1)], dtype=np.int64)
    mid = 0.5 * (edges[:-1] + edges[1:]) / float(n_steps)
    return edges[:-1], mid


def drift_models(opts, nominal_model, bases, drift, mids):
    """The chain of every base structure (``bases``: the nominal, then the variants): for each,
    one structure per segment, its mast stiffnesses (``EI_x``, ``EI_y``, ``GJ``) the base's times
    ``1 + drift * mid`` (``mids``: :func:`drift_segments`'s), its mass and damping the base's, its
    modes aligned to the nominal's; in the order base-major (structure ``b * len(mids) + j``
    is base ``b``'s segment ``j``).  Scaling every stiffness of the axially rigid mast by one
    factor scales its stiffness matrix, so a chain's modes are its base's (to the eigensolver's
    rounding) and its frequencies the base's times the factor's square root."""
    out = []
    for base in bases:
        p = base.params
        ov = dict(opts.model_overrides or {})
        ov.update(mast_mass_per_length=p.mast_mass_per_length, reflector_mass=p.reflector_mass, damping_ratio=p.damping_ratio)
        for mid in np.asarray(mids, float).tolist():
            f = 1.0 + drift * mid
            ov.update(mast_ei_x=p.mast_ei_x * f, mast_ei_y=p.mast_ei_y * f, mast_gj=p.mast_gj * f)
            out.append(make_model(opts.config, n_modes=int(opts.n_modes), align_modes_to=nominal_model, **ov))
    return out
