"""Policies for the SCOLE envs: an actor with a linear path beside its MLP.

:class:`LinearMlpPolicy` is an SB3 ``ActorCriticPolicy`` (PPO, A2C) whose action mean is

    mean = W_lin f(obs) + W_mlp mlp(obs) + b

``f`` the observation in linear units divided by ``linear_scale`` (:func:`agents.wrappers.
linear_observation`: one unit is one tolerance, or the rate, amplitude ... that gives it) and
clipped to [-1, 1]; ``mlp`` the usual tanh MLP of the asinh observation.  The linear
path is a state feedback, the form LQR proves sufficient near the band; the MLP adds a bounded
correction.  Both output weights start at zero (``zero_init=True``); :func:`clone_linear` sets
the linear path to a classical controller's gain by least squares.  Use it by class, ``PPO(LinearMlpPolicy, env, policy_kwargs={...})``, or by name
(``policy: LinearMlpPolicy`` in a hyperparameter file): importing this module registers the name
with PPO, which is how rl-zoo3 finds it (``--gym-packages agents.policies``).

:class:`LinearActorPolicy` (PPO) and :class:`LinearActorSACPolicy` (SAC; both ``policy:
LinearActorPolicy`` in a file, registered with each algorithm) have no MLP in the actor: the
action mean is the linear state feedback ``W x + b`` of the observation in tolerances, from zero,
and the critics are MLPs of the asinh observation.  With gSDE their exploration is a
perturbation of the gain, ``E x``, as ARS explores: the policy PPO learns from scratch
(``agents/hyperparams/scratch/``; docs/results.md).
"""

from __future__ import annotations

import numpy as np
import torch as th
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.policies import ActorCriticPolicy, ContinuousCritic
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, MlpExtractor, create_mlp
from stable_baselines3.sac.policies import Actor, SACPolicy

from scole_gym.wrappers import ASINH_1000

from .wrappers import DEFAULT_OBSERVATION_TRANSFORM

__all__ = ["LinearActorPolicy", "LinearActorSACPolicy", "LinearMlpPolicy", "LinearUnits", "QuadraticCritic", "SaturatedLinearHead",
           "behaviour_clone", "clone_controller", "clone_linear", "controller_rollouts", "linear_units", "regression_loss"]


class _LinearBesideMlp(MlpExtractor):
    """An ``MlpExtractor`` whose actor latent is ``[f(obs), mlp(obs)]`` (the critic's is the MLP's)."""

    def __init__(self, feature_dim, net_arch, activation_fn, device, linear_scale, n_unscaled=2):
        super().__init__(feature_dim, net_arch, activation_fn, device)
        self.linear_scale, self.n_unscaled = float(linear_scale), int(n_unscaled)
        self.n_linear = feature_dim
        self.latent_dim_pi += feature_dim

    def linear_features(self, obs):
        """``f(obs)``: the state entries in linear units / ``linear_scale``, clipped to [-1, 1];
        the trailing ``n_unscaled`` entries (the time's, and the target's) as they are."""
        n = self.n_unscaled
        f = linear_units(obs, self.linear_scale, n)
        return th.cat([th.clamp(f[..., : f.shape[-1] - n], -1.0, 1.0), f[..., f.shape[-1] - n :]], dim=-1)

    def forward_actor(self, features):  # (MlpExtractor.forward calls it)
        return th.cat([self.linear_features(features), self.policy_net(features)], dim=-1)


class _LinearPathPolicy(ActorCriticPolicy):
    """The part :class:`LinearMlpPolicy` and :class:`LinearActorPolicy` share: ``linear_scale``
    and ``zero_init``, the actor latent built by ``_extractor``, and the action layer's zero start."""

    _extractor = None  # the MlpExtractor class: (feature_dim, net_arch, activation_fn, device, linear_scale, n_unscaled)
    _default_scale = 1.0
    takes_n_unscaled = True  # agents.factory.make_agent sets ``n_unscaled`` from the env

    def __init__(self, *args, linear_scale=None, zero_init=True, n_unscaled=2, **kwargs):
        from scole_gym.validation import check_bool, check_int, check_positive

        scale = self._default_scale if linear_scale is None else linear_scale
        self.linear_scale, self.zero_init = check_positive("linear_scale", scale), check_bool("zero_init", zero_init)
        self.n_unscaled = check_int("n_unscaled", n_unscaled, 0)
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self):
        self.mlp_extractor = self._extractor(self.features_dim, self.net_arch, self.activation_fn, self.device, self.linear_scale,
                                             self.n_unscaled)

    def _build(self, lr_schedule):
        super()._build(lr_schedule)
        if self.zero_init:
            with th.no_grad():
                self.action_net.weight.zero_()
                self.action_net.bias.zero_()

    def _get_constructor_parameters(self):
        data = super()._get_constructor_parameters()
        data.update(linear_scale=self.linear_scale, zero_init=self.zero_init, n_unscaled=self.n_unscaled)
        return data


class SaturatedLinearHead(th.nn.Module):
    """The action layer of :class:`LinearMlpPolicy` with ``saturate_linear=True``: of the latent
    ``[f, h]`` (the linear path's ``n_linear`` features, then the MLP's), the mean
    ``clip(W_f f + b, -bound, bound) + W_h h``.  The linear path is clipped at the actuator limits
    (``bound`` 1), as the env clips a command: alone it flies as the controller it was cloned
    from, however high its gain, and the MLP's share stays within a few limits.  ``weight`` and
    ``bias`` have the layout of ``nn.Linear``'s (``set_linear``, ``clone_linear`` work on it)."""

    def __init__(self, in_features, out_features, n_linear, bound=1.0):
        super().__init__()
        self.in_features, self.out_features, self.n_linear, self.bound = int(in_features), int(out_features), int(n_linear), float(bound)
        self.weight = th.nn.Parameter(th.zeros(self.out_features, self.in_features))
        self.bias = th.nn.Parameter(th.zeros(self.out_features))

    def forward(self, latent):
        n = self.n_linear
        lin = th.nn.functional.linear(latent[..., :n], self.weight[:, :n], self.bias)
        return th.clamp(lin, -self.bound, self.bound) + th.nn.functional.linear(latent[..., n:], self.weight[:, n:])


class LinearMlpPolicy(_LinearPathPolicy):
    """``ActorCriticPolicy`` with a linear path beside the actor's MLP (see the module).

    Extra keyword arguments: ``linear_scale`` (linear units per unit of the linear path's
    input, default 1000: one unit is 1000 tolerances, 20 deg), ``zero_init`` (start both
    output weights and the bias at zero, default True) and ``saturate_linear`` (default False:
    the mean ``W [f, mlp] + b``; True: ``clip(W_f f + b, -1, 1) + W_mlp mlp``,
    :class:`SaturatedLinearHead`, the student's: :mod:`agents.student`).  The observation must
    be the asinh one (``observation_transform="asinh"``, :class:`scole_gym.wrappers.AsinhObservation`)."""

    _extractor = _LinearBesideMlp
    _default_scale = 1000.0

    def __init__(self, *args, saturate_linear=False, **kwargs):
        from scole_gym.validation import check_bool

        self.saturate_linear = check_bool("saturate_linear", saturate_linear)
        super().__init__(*args, **kwargs)

    def _build(self, lr_schedule):
        super()._build(lr_schedule)
        if self.saturate_linear:
            old = self.action_net
            head = SaturatedLinearHead(old.in_features, old.out_features, self.mlp_extractor.n_linear)
            with th.no_grad():
                head.weight.copy_(old.weight)
                head.bias.copy_(old.bias)
            self.action_net = head.to(old.weight.device)
            # the optimizer of the new parameters (SB3 made it for the old layer's)
            self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)

    def _get_constructor_parameters(self):
        data = super()._get_constructor_parameters()
        data.update(saturate_linear=self.saturate_linear)
        return data

    def set_linear(self, weight, bias):
        """Set the linear path to ``mean = weight @ f(obs) + bias`` and the MLP's output weights
        to zero (``weight`` (n_act, n_obs), ``bias`` (n_act,), in the units of ``f``)."""
        n_lin = self.mlp_extractor.n_linear
        weight, bias = np.asarray(weight, np.float32), np.asarray(bias, np.float32)
        if weight.shape != (self.action_net.out_features, n_lin) or bias.shape != (self.action_net.out_features,):
            raise ValueError(
                f"weight {weight.shape} / bias {bias.shape} do not fit; allowed: "
                f"({self.action_net.out_features}, {n_lin}) and ({self.action_net.out_features},)"
            )
        with th.no_grad():
            self.action_net.weight.zero_()
            self.action_net.weight[:, :n_lin] = th.as_tensor(weight)
            self.action_net.bias[:] = th.as_tensor(bias)


def clone_linear(policy, observations, actions, margin=0.999):
    """Fit ``policy``'s linear path to a teacher's ``actions`` (n, n_act) on ``observations``
    (n, n_obs) by least squares, per actuator on the samples where the teacher is not saturated
    (``|a| < margin``), and set it (:meth:`LinearMlpPolicy.set_linear`).  Returns the R^2 of
    each actuator's fit (1 for a teacher that is an affine state feedback)."""
    obs = th.as_tensor(np.asarray(observations, np.float32))
    with th.no_grad():
        f = policy.mlp_extractor.linear_features(obs).double().numpy()
    a = np.asarray(actions, np.float64)
    X = np.hstack([f, np.ones((len(f), 1))])
    W, r2 = np.zeros((a.shape[1], X.shape[1])), np.zeros(a.shape[1])
    for j in range(a.shape[1]):
        keep = np.abs(a[:, j]) < margin
        if keep.sum() <= X.shape[1]:
            raise ValueError(f"actuator {j}: {int(keep.sum())} unsaturated samples; need more than {X.shape[1]}")
        W[j] = np.linalg.lstsq(X[keep], a[keep, j], rcond=None)[0]
        res = a[keep, j] - X[keep] @ W[j]
        r2[j] = 1.0 - res.var() / max(a[keep, j].var(), 1e-300)
    policy.set_linear(W[:, :-1], W[:, -1])
    return r2


def controller_teacher(name, env_id, env_kwargs):
    """The classical controller ``name`` (a ``baselines`` name) built for ``gym.make(env_id,
    **env_kwargs)`` run on after settling, as :func:`controller_rollouts` builds its teacher; a
    controller that does not suit the env (its reference, observation ...) raises ``ValueError``
    saying why.  An env the options cannot make raises the env's own error."""
    import gymnasium as gym

    from baselines import make_baseline

    env = gym.make(env_id, **{**(env_kwargs or {}), "terminate_on_settle": False})
    try:
        return make_baseline(name, env)
    finally:
        env.close()


def controller_rollouts(name, env_id, env_kwargs, episodes=64, seed=10_000, observation_transform=DEFAULT_OBSERVATION_TRANSFORM):
    """A classical controller's (``baselines`` name) observations and actions on ``episodes``
    of its own whole records (one batched env, copy i seeded ``seed + i``, running on after
    settling): two arrays (episodes x steps, n_obs) and (episodes x steps, n_act), the
    observations those a policy of ``observation_transform`` observes (the transform applied
    once, by the batched env, to the env's observation; default the asinh one), the controller
    flying on the env's own (linear units; built by :func:`controller_teacher`)."""
    from .batched import BatchedVecEnv

    kw = {**(env_kwargs or {}), "terminate_on_settle": False}
    venv = BatchedVecEnv(env_id, episodes, kw, observation_transform=observation_transform)
    venv.seed(seed)
    teacher = controller_teacher(name, env_id, kw)
    obs, xs, ys = venv.reset(), [], []
    for _ in range(venv.task.max_steps):
        act, _ = teacher.predict(venv.env_observation)
        xs.append(obs.copy())
        ys.append(act)
        obs, *_ = venv.step(act)
    venv.close()
    return np.concatenate(xs), np.concatenate(ys)


def clone_controller(policy, name, env_id, env_kwargs, episodes=64, seed=10_000):
    """Set ``policy``'s linear path to the classical controller ``name`` fitted on its own
    rollouts (:func:`controller_rollouts`, :func:`clone_linear`); returns the R^2 per actuator."""
    if not isinstance(policy, LinearMlpPolicy):
        raise ValueError(f"cloning {name!r} needs a LinearMlpPolicy; got {type(policy).__name__}")
    return clone_linear(policy, *controller_rollouts(name, env_id, env_kwargs, episodes, seed))


def _actor_mean(policy, x):
    """The actor's mean action of an ``ActorCriticPolicy`` on the observations ``x`` (a tensor)."""
    return policy.action_net(policy.mlp_extractor.forward_actor(policy.extract_features(x, policy.pi_features_extractor)))


def regression_loss(policy, xs, ys):
    """The mean squared difference of ``policy``'s actor mean on the observations ``xs`` and the
    actions ``ys`` (arrays, as :func:`controller_rollouts` gives them): what :func:`behaviour_clone`
    lowers, a float."""
    with th.no_grad():
        return float(((_actor_mean(policy, th.as_tensor(xs)) - th.as_tensor(ys)) ** 2).mean())


def behaviour_clone(policy, name, env_id, env_kwargs, observation_transform=DEFAULT_OBSERVATION_TRANSFORM, episodes=64, seed=10_000,
                    epochs=300, batch_size=4096, learning_rate=1e-3, progress=False):
    """Fit the actor mean of ``policy`` (an ``ActorCriticPolicy``, PPO's: an MLP) to the classical
    controller ``name``'s actions on ``episodes`` of its own rollouts (:func:`controller_rollouts`,
    on ``env_kwargs``, from ``seed``, observed through ``observation_transform``): ``epochs`` passes
    of Adam (``learning_rate``) on the mean squared error, in shuffled minibatches of ``batch_size``.
    The shuffles are ``th.randperm`` draws from torch's *global* generator, in the state it is in
    when called: in ``train_run``, as SB3's ``set_random_seed`` (the model's seed) and the model's
    construction left it (seed it, or fork it with ``torch.random.fork_rng``, for a fit of its own).
    ``progress``: a bar over the epochs on stderr (the last minibatch's loss beside it; it draws
    nothing, the fit is the same without it).  The learnability study's fit of its ``bc`` rows, the
    ``behaviour_cloning`` setting of ``train_run``.  Returns ``(loss before, loss after)`` on the
    rollouts (:func:`regression_loss`)."""
    from tqdm.auto import tqdm

    xs, ys = controller_rollouts(name, env_id, env_kwargs, episodes, seed, observation_transform=observation_transform)
    before = regression_loss(policy, xs, ys)
    x, y = th.as_tensor(xs), th.as_tensor(ys)
    opt = th.optim.Adam(policy.parameters(), lr=learning_rate)
    bar = tqdm(range(int(epochs)), desc=f"behaviour cloning of {name} (epochs)", disable=not progress)
    for _ in bar:
        for idx in th.randperm(len(x)).split(int(batch_size)):
            loss = ((_actor_mean(policy, x[idx]) - y[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        if progress:
            bar.set_postfix(mse=f"{loss.item():.4g}", refresh=False)
    bar.close()
    return before, regression_loss(policy, xs, ys)


def linear_units(obs, scale=1.0, n_unscaled=2):
    """The asinh observation (:class:`scole_gym.wrappers.AsinhObservation`) in linear units (one unit one tolerance, the rate,
    amplitude ... that gives it; :func:`agents.wrappers.linear_observation`) divided by
    ``scale``, its trailing ``n_unscaled`` entries as they are (2, the time entries; 5 with the
    target's, ``observe_target``: :func:`agents.wrappers.unscaled_entries`): a torch tensor of
    the same shape."""
    k = obs.shape[-1] - int(n_unscaled)
    # (not scole_gym.wrappers.linear_of_asinh: this is the inverse in torch, inside the policy's
    # graph (gradients, the device), and clamped at 1.5, ~3e4 units, so that a diverged state's
    # 10 gives no overflowing feature; the numpy one clips at ROUND_TRIP_LIMIT)
    state = th.sinh(th.clamp(obs[..., :k], -1.5, 1.5) * ASINH_1000) / scale
    return th.cat([state, obs[..., k:]], dim=-1)


class _LinearActorExtractor(MlpExtractor):
    """An ``MlpExtractor`` whose actor latent is the observation in linear units and whose
    critic is the usual MLP of the asinh observation."""

    def __init__(self, feature_dim, net_arch, activation_fn, device, linear_scale, n_unscaled=2):
        pi_free = {"pi": [], "vf": net_arch.get("vf", []) if isinstance(net_arch, dict) else list(net_arch)}
        super().__init__(feature_dim, pi_free, activation_fn, device)
        self.latent_dim_pi, self.linear_scale, self.n_unscaled = feature_dim, float(linear_scale), int(n_unscaled)

    def forward_actor(self, features):
        return linear_units(features, self.linear_scale, self.n_unscaled)


class LinearActorPolicy(_LinearPathPolicy):
    """``ActorCriticPolicy`` (PPO) whose action mean is a linear state feedback,
    ``mean = W x + b`` with ``x`` the observation in linear units (:func:`linear_units`: the
    policy ARS finds, and LQR's form), and whose critic is an MLP of the asinh
    observation: the critic's inputs stay within [-1.5, 1.5] while the actor acts on tolerances.

    With ``use_sde=True`` the exploration (gSDE) is ``E x``, a perturbation of the feedback gain
    held for the noise's lifetime, as ARS perturbs its weights; ``log_std_init`` is then the log
    of the standard deviation of each entry of ``E`` (per tolerance).  ``W`` and ``b`` start at
    zero (``zero_init=True``), the policy that adds nothing to the env's reference.  Use
    ``net_arch=dict(vf=[64, 64])`` (the actor has no hidden layer; a ``pi`` entry is ignored).
    ``linear_scale`` (default 1) divides the state's entries; ``n_unscaled`` (default 2, set from
    the env by ``agents.factory.make_agent``) is the number of trailing entries left as they are:
    the time's, and on a maneuver distribution (``observe_target``) the target's, 5.  The observation must be the asinh
    one (``observation_transform="asinh"``, :class:`scole_gym.wrappers.AsinhObservation`)."""

    _extractor = _LinearActorExtractor


class LinearUnits(BaseFeaturesExtractor):
    """Features extractor: the SCOLE env's asinh observation in linear units (:func:`linear_units`)
    and a constant 1, all divided by ``scale`` (the constant stands for a bias in the same
    units); with ``scale_all=False`` the state entries alone divided by ``scale``, no constant."""

    def __init__(self, observation_space, scale=1.0, scale_all=True, n_unscaled=2):
        self.scale, self.scale_all, self.n_unscaled = float(scale), bool(scale_all), int(n_unscaled)
        super().__init__(observation_space, int(np.prod(observation_space.shape)) + int(self.scale_all))

    def forward(self, observations):
        obs = th.flatten(observations, start_dim=1)
        if not self.scale_all:
            return linear_units(obs, self.scale, self.n_unscaled)
        x = linear_units(obs, 1.0, self.n_unscaled)
        return th.cat([x, th.ones_like(x[:, :1])], dim=1) / self.scale


class QuadraticCritic(ContinuousCritic):
    """SAC critics quadratic in the action: ``Q(s, a) = V(s) - 1/2 |L(s)^T (a - m(s))|^2``.

    Each critic is one MLP of the features (``net_arch``) with three heads: the value ``V``, the
    critic's own best action ``m`` (in [-1, 1], tanh) and a lower-triangular ``L`` (its diagonal
    positive, softplus), so that ``P = L L^T`` is the curvature (the normalized-advantage form of
    Gu et al., 2016).  The action gradient ``-P (a - m)`` is smooth and points at ``m`` however
    small the action's share of ``Q`` is.  Built by :class:`LinearActorSACPolicy` with
    ``critic_form="quadratic"``."""

    def __init__(self, observation_space, action_space, net_arch, features_extractor, features_dim, activation_fn=th.nn.ReLU,
                 normalize_images=True, n_critics=2, share_features_extractor=True):
        super().__init__(observation_space, action_space, net_arch, features_extractor, features_dim, activation_fn,
                         normalize_images, n_critics, share_features_extractor)
        n = int(np.prod(action_space.shape))
        self._n_act = n
        self.register_buffer("_tril", th.tril_indices(n, n), persistent=False)  # moves with .to(device)
        self.q_networks = []
        for idx in range(n_critics):
            q_net = th.nn.Sequential(*create_mlp(features_dim, 1 + n + n * (n + 1) // 2, net_arch, activation_fn))
            self.add_module(f"qf{idx}", q_net)
            self.q_networks.append(q_net)

    def _q(self, q_net, features, actions):
        out = q_net(features)
        n = self._n_act
        value, best, raw = out[:, :1], th.tanh(out[:, 1 : 1 + n]), out[:, 1 + n :]
        L = th.zeros(out.shape[0], n, n, dtype=out.dtype, device=out.device)
        L[:, self._tril[0], self._tril[1]] = raw
        diag = th.arange(n, device=out.device)
        L[:, diag, diag] = th.nn.functional.softplus(L[:, diag, diag]) + 1e-3
        lt_d = th.bmm(L.transpose(1, 2), (actions - best).unsqueeze(-1)).squeeze(-1)
        return value - 0.5 * (lt_d**2).sum(dim=1, keepdim=True)

    def forward(self, obs, actions):
        with th.set_grad_enabled(not self.share_features_extractor):
            features = self.extract_features(obs, self.features_extractor)
        return tuple(self._q(q_net, features, actions) for q_net in self.q_networks)

    def q1_forward(self, obs, actions):
        with th.no_grad():
            features = self.extract_features(obs, self.features_extractor)
        return self._q(self.q_networks[0], features, actions)


class LinearActorSACPolicy(SACPolicy):
    """SAC's policy with a linear actor, ``mean = [W b] [x 1] / linear_scale`` on the observation
    in linear units (features extractor :class:`LinearUnits`, no hidden layer), and critics that
    are MLPs of the asinh observation (``net_arch=dict(pi=[], qf=[256, 256])``; a
    ``pi`` entry other than [] is an error).  Every actor parameter, the bias and the weights of
    the time entries included, is in units of ``1 / linear_scale``: Adam moves each parameter by
    about the learning rate per step, so ``linear_scale`` divides the actor's steps in the gain
    (SB3's SAC has one learning rate for the actor and the critics).  ``scale_all=False``
    divides the state's entries alone and keeps the layer's own bias.  As
    :class:`LinearActorPolicy`: gSDE (``use_sde=True``) perturbs the gain, the weights start at
    zero (``zero_init``); SAC squashes the action with tanh.  ``learn_log_std=False`` holds the
    gSDE noise at ``log_std_init`` (no gradient step moves it), so the exploration stays the size
    it was set to.  ``critic_form="quadratic"`` makes the critics :class:`QuadraticCritic` (quadratic
    in the action); ``"mlp"`` (the default) is SB3's.  The name ``LinearActorPolicy`` in a
    hyperparameter file means this class for SAC.  ``n_unscaled``: the observation's trailing
    entries left as they are (as :class:`LinearActorPolicy`'s)."""

    takes_n_unscaled = True

    def __init__(self, observation_space, action_space, lr_schedule, net_arch=None, *args, linear_scale=1.0, scale_all=True,
                 zero_init=True, learn_log_std=True, critic_form="mlp", n_unscaled=2, **kwargs):
        from scole_gym.validation import check_bool, check_int, check_positive, fail

        pi = net_arch.get("pi", []) if isinstance(net_arch, dict) else (None if net_arch is None else list(net_arch))
        if pi not in (None, []):
            raise ValueError(f"net_arch={net_arch!r}: the actor of LinearActorPolicy is linear; allowed: dict(pi=[], qf=[...])")
        qf = net_arch.get("qf", [256, 256]) if isinstance(net_arch, dict) else [256, 256]
        self.linear_scale, self.zero_init = check_positive("linear_scale", linear_scale), check_bool("zero_init", zero_init)
        self.scale_all = check_bool("scale_all", scale_all)
        self.learn_log_std = check_bool("learn_log_std", learn_log_std)
        self.n_unscaled = check_int("n_unscaled", n_unscaled, 0)
        if critic_form not in ("mlp", "quadratic"):
            fail("critic_form", critic_form, "'mlp' or 'quadratic'")
        self.critic_form = critic_form
        kwargs["share_features_extractor"] = False
        super().__init__(observation_space, action_space, lr_schedule, {"pi": [], "qf": qf}, *args, **kwargs)

    def make_actor(self, features_extractor=None):
        features = LinearUnits(self.observation_space, self.linear_scale, self.scale_all, self.n_unscaled)
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features)
        actor = Actor(**actor_kwargs)
        lin = actor.mu[0] if isinstance(actor.mu, th.nn.Sequential) else actor.mu
        # the bias is the constant feature's weight (scale_all) or the layer's own
        mu = th.nn.Linear(lin.in_features, lin.out_features, bias=not self.scale_all)
        if self.zero_init:
            with th.no_grad():
                for p in mu.parameters():
                    p.zero_()
        if isinstance(actor.mu, th.nn.Sequential):
            actor.mu[0] = mu
        else:
            actor.mu = mu
        if not self.learn_log_std:
            if not isinstance(getattr(actor, "log_std", None), th.nn.Parameter):
                raise ValueError("learn_log_std=False holds the gSDE noise fixed; it needs use_sde=True "
                                 "(without gSDE the noise is a layer of the state, not a parameter)")
            actor.log_std.requires_grad_(False)  # Adam skips a parameter without a gradient
        return actor.to(self.device)

    def make_critic(self, features_extractor=None):
        if self.critic_form == "mlp":
            return super().make_critic(features_extractor)
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return QuadraticCritic(**critic_kwargs).to(self.device)

    def _get_constructor_parameters(self):
        data = super()._get_constructor_parameters()
        data.update(linear_scale=self.linear_scale, scale_all=self.scale_all, zero_init=self.zero_init,
                    learn_log_std=self.learn_log_std, critic_form=self.critic_form, n_unscaled=self.n_unscaled)
        return data


PPO.policy_aliases.setdefault("LinearMlpPolicy", LinearMlpPolicy)
PPO.policy_aliases.setdefault("LinearActorPolicy", LinearActorPolicy)
SAC.policy_aliases.setdefault("LinearActorPolicy", LinearActorSACPolicy)
