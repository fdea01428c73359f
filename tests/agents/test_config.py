"""A run's configuration means what it meant before the configuration type: every shipped
hyperparameter file and every set of tests/agents/hyperparams_cases.py gives the validated set
(its values, types and key order), the ``hyperparams.yml`` and the SB3 arguments, or the error
message, that main's ``agents.hyperparams`` gave (tests/agents/data/hyperparams_snapshot.json,
written by tests/agents/make_config_snapshot.py from 0a4f338, every value tagged with its type;
kept as generated, the settings added since (the curriculum's, the wall-clock budget's) applied to the expectation by
_after_the_new_settings)."""

import json
import os

import pytest

from tests.agents import make_config_snapshot as snap
from tests.agents.hyperparams_cases import BAD, GOOD

SNAPSHOT_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "hyperparams_snapshot.json")
with open(SNAPSHOT_PATH) as _f:
    SNAPSHOT = json.load(_f)


#: the code before the configuration type: the snapshot must be made from it
SOURCE_COMMIT = "0a4f338"


def test_the_snapshot_is_made_from_the_code_before_the_change():
    assert SNAPSHOT["commit"].startswith(SOURCE_COMMIT), SNAPSHOT["commit"]


def test_the_snapshot_tells_types_apart():
    assert len({json.dumps(snap.tag(v)) for v in (1, 1.0, True, "1", None, [1], (1,), {"a": 1})}) == 8


def test_the_snapshot_covers_every_shipped_file_and_case():
    assert sorted(SNAPSHOT["files"]) == sorted(snap.shipped_files())
    assert sorted(SNAPSHOT["cases"]) == sorted(name for name, _, _ in GOOD + BAD)


def test_the_curriculum_is_a_setting_checked_by_check_curriculum():
    """``curriculum``: a RunConfig field (default None, left out of the flat set where not given),
    checked by agents.curriculum.check_curriculum with the set's randomize; in env_kwargs refused."""
    from agents.config import SETTINGS, RunConfig

    hp = {"n_timesteps": 100, "env_kwargs": {"randomize": {"initial": 0.5}}}
    assert RunConfig("ppo", n_timesteps=100).curriculum is None and "curriculum" not in RunConfig("ppo", n_timesteps=100).hyperparams()
    assert not SETTINGS["curriculum"].zoo
    cfg = RunConfig.from_hyperparams({**hp, "curriculum": {"initial": 0, "steps": 10}}, "ppo")
    assert cfg.curriculum == {"stages": None, "initial": 0.0, "steps": 10} and cfg.hyperparams()["curriculum"] == cfg.curriculum
    assert cfg.to_document("scole_gym/OrbitSlew-v0")["train.py"]["curriculum"] == cfg.curriculum
    with pytest.raises(ValueError, match=r"row x: curriculum\['initial'\]=0.5 is not allowed; allowed: only with randomize"):
        RunConfig.from_hyperparams({"n_timesteps": 100, "curriculum": {"initial": 0.5, "steps": 10}}, "ppo", source="row x")
    with pytest.raises(ValueError, match=r"curriculum\['steps'\]"):
        RunConfig.from_hyperparams({**hp, "curriculum": {"tolerance_deg": 1.0, "steps": 0}}, "ars")
    with pytest.raises(ValueError, match=r"env_kwargs.curriculum=\{'steps': 5\} is not allowed .*; allowed: curriculum as a key of a "
                                         r"hyperparameter file's 'train.py' section, given with train.py --hyperparams FILE"):
        RunConfig.from_hyperparams({"n_timesteps": 100, "env_kwargs": {"curriculum": {"steps": 5}}}, "sac")


@pytest.mark.parametrize("rel", sorted(SNAPSHOT["files"]))
def test_shipped_file_loads_as_on_main(rel):
    import agents.hyperparams as H

    want = SNAPSHOT["files"][rel]
    hp = H.load_hyperparams(want["env_id"], want["algo"], os.path.join(H.DEFAULT_HYPERPARAMS_DIR, rel))
    got = snap.file_record(want["env_id"], hp)
    for key in ("hyperparams", "keys", "sb3_kwargs"):
        assert got[key] == want[key], key
    assert got["hyperparams_yml"] == _with_the_transform_wrapper(want["env_id"], hp, want["hyperparams_yml"])


def _with_the_transform_wrapper(env_id, hp, yml):
    """The file layout's expectation since the env observes linear units (branch obsunits), from
    its record at 0a4f338: the same document with the set's observation transform's wrapper
    (``scole_gym.wrappers.AsinhObservation`` for ``asinh``, ``AsinhRoundTrip`` for ``linear``)
    appended to the env section's ``env_wrapper`` (made if absent, last), which rl-zoo3 applies."""
    import yaml

    doc = yaml.safe_load(yml)
    name = {"asinh": "scole_gym.wrappers.AsinhObservation", "linear": "scole_gym.wrappers.AsinhRoundTrip"}[hp["observation_transform"]]
    section = doc[env_id]
    section["env_wrapper"] = section.pop("env_wrapper", []) + [name]
    return yaml.safe_dump(doc, sort_keys=False)


#: the snapshot's last allowed project key at 0a4f338, and the settings added after it: the
#: curriculum's (branch curric), the wall-clock budget's and the study's rows' (branch files),
#: the last six rows' (branch rows: eval_env_kwargs, behaviour_cloning, ars_zero_time_weights)
_LAST_PROJECT_KEY, _NEW_SETTINGS_KEYS = ("'frame_stack']",
                                         "'frame_stack', 'curriculum', 'max_minutes', 'shaping', 'ars_common_random_numbers', "
                                         "'eval_env_kwargs', 'behaviour_cloning', 'ars_zero_time_weights']")


def _after_the_new_settings(name, record):
    """The case's expectation since the settings added after 0a4f338, from its record then (the
    snapshot is kept as generated): ``ars-unknown``'s list of allowed keys ends in the new
    ``curriculum`` (the curriculum's move, branch curric), ``max_minutes`` (the wall-clock
    budget), ``shaping`` and ``ars_common_random_numbers`` (the study's rows as files, branch
    files), ``eval_env_kwargs``, ``behaviour_cloning`` and ``ars_zero_time_weights`` (the last six
    rows, branch rows) settings (RunConfig's SETTINGS, last); ``budget-zero``'s refusal of 0 steps
    says that ARS with its zero policy may train none too (branch rows: the row that trains
    nothing); every other case its record."""
    if name == "budget-zero":
        old = "(0 only with a student: the clone alone)"
        assert record["message"].endswith(old), record["message"]
        new = "(0 only with a student: the clone alone, or for ARS with zero_policy: the zero policy untrained)"
        return {**record, "message": record["message"][:-len(old)] + new}
    if name != "ars-unknown":
        return record
    assert record["message"].endswith(_LAST_PROJECT_KEY), record["message"]
    return {**record, "message": record["message"][:-len(_LAST_PROJECT_KEY)] + _NEW_SETTINGS_KEYS}


#: the reasons of the refusals that called the asinh observation the env's own, as recorded at
#: 0a4f338, and as they read since the env observes linear units (branch obsfix)
_ASINH_REASONS = (
    ("(the policy reads the env's own observation layout, its trailing entries the time's)",
     "(the policy reads one asinh observation, no entries appended, its trailing entries the time's)"),
    ("(the policy reads the env's own observation and takes the linear units itself)",
     "(the policy reads the asinh observation and takes the linear units itself)"),
    ("(LinearMlpPolicy reads the env's own observation)", "(LinearMlpPolicy reads the asinh observation)"),
)
#: the cases whose recorded message gives one of those reasons
_ASINH_REASON_CASES = ("transform-linear-actor", "past-actions-policy", "frame-stack-policy", "clone-transform")


def _after_the_observation_units(name, record):
    """The case's expectation since the env observes linear units (branch obsfix), from its
    record: the cases of :data:`_ASINH_REASON_CASES` give their reason as the asinh observation
    (:data:`_ASINH_REASONS`: the old text must be in the record, once), the message otherwise
    the same; every other case its record."""
    if name not in _ASINH_REASON_CASES:
        return record
    message = record["message"]
    hits = [(old, new) for old, new in _ASINH_REASONS if old in message]
    assert len(hits) == 1 and message.count(hits[0][0]) == 1, message
    return {**record, "message": message.replace(*hits[0])}


@pytest.mark.parametrize("name,algo,hp", GOOD + BAD, ids=[c[0] for c in GOOD + BAD])
def test_case_validates_as_on_main(name, algo, hp):
    want = _after_the_observation_units(name, _after_the_new_settings(name, SNAPSHOT["cases"][name]))
    assert snap.case_record(algo, hp) == want


# -- the configuration type ------------------------------------------------------------------------
#: main's hand-written key lists (agents/hyperparams.py at 3adac6f), which the type now derives,
#: with the curriculum's setting (branch curric: a key of the train.py section, no env option) and
#: the wall-clock budget's and the study rows' (branch files: max_minutes, agents.callbacks.WallClockStop; shaping,
#: ars_common_random_numbers; branch rows: eval_env_kwargs, behaviour_cloning, ars_zero_time_weights) last
MAIN_AGENT_KEYS = ("n_timesteps", "n_envs", "vec_env", "normalize", "env_kwargs", "residual", "eval", "checkpoint_every",
                   "save_replay_buffer", "observation_transform", "clone", "critic_warmup", "ars_objective", "past_actions", "student",
                   "frame_stack", "curriculum", "max_minutes", "shaping", "ars_common_random_numbers", "eval_env_kwargs",
                   "behaviour_cloning", "ars_zero_time_weights")
MAIN_PROJECT_KEYS = ("vec_env", "eval", "checkpoint_every", "save_replay_buffer", "observation_transform", "clone", "critic_warmup",
                     "ars_objective", "past_actions", "student", "frame_stack", "curriculum", "max_minutes", "shaping",
                     "ars_common_random_numbers", "eval_env_kwargs", "behaviour_cloning", "ars_zero_time_weights")


def test_the_key_lists_come_from_the_type_as_main_wrote_them():
    from agents.config import AGENT_KEYS, EVAL_DEFAULTS, PROJECT_KEYS, EvalConfig

    assert AGENT_KEYS == MAIN_AGENT_KEYS and PROJECT_KEYS == MAIN_PROJECT_KEYS
    assert dict(EVAL_DEFAULTS) == {"every": 50_000, "episodes": 3, "seed": 1000} == EvalConfig().as_dict()


@pytest.mark.parametrize("rel", sorted(SNAPSHOT["files"]))
def test_shipped_file_round_trips_through_the_type(rel):
    import agents.hyperparams as H
    from agents.config import RunConfig

    want = SNAPSHOT["files"][rel]
    cfg = RunConfig.load(want["env_id"], want["algo"], os.path.join(H.DEFAULT_HYPERPARAMS_DIR, rel))
    assert snap.tag(cfg.hyperparams()) == want["hyperparams"] and list(cfg.hyperparams()) == want["keys"]
    again = RunConfig.from_document(cfg.to_document(want["env_id"]), want["env_id"], want["algo"])
    assert again == cfg and RunConfig.from_hyperparams(cfg.hyperparams(), cfg.algo) == cfg
    flat = want["hyperparams"]["dict"]
    assert snap.tag(cfg.eval.as_dict()) == flat["eval"] and snap.tag(cfg.residual.as_dict()) == flat["residual"]
    assert snap.tag(cfg.n_timesteps) == flat["n_timesteps"] and snap.tag(cfg.agent["policy"]) == flat["policy"]


def test_the_type_is_frozen_and_its_constructor_validates():
    import dataclasses

    from agents.config import ResidualConfig, RunConfig
    from agents.residual import DEFAULT_RESIDUAL_SCALE, PURE_SCALE

    cfg = RunConfig("ppo", n_timesteps=1000, residual=ResidualConfig("lqr"))
    assert cfg.residual.scale == DEFAULT_RESIDUAL_SCALE and ResidualConfig().scale == PURE_SCALE
    assert cfg.vec_env == "dummy" and cfg.checkpoint_every == cfg.eval.every and cfg.agent == {"policy": "MlpPolicy"}
    assert cfg == RunConfig.from_hyperparams({"n_timesteps": 1000, "residual": {"base": "lqr"}}, "ppo")
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.n_timesteps = 5
    with pytest.raises(ValueError, match=r"n_timesteps=0 is not allowed; allowed: an integer >= 1"):
        RunConfig("ppo", n_timesteps=0)
    with pytest.raises(ValueError, match=r"vec_env='dummy' is not allowed for ARS; allowed: \['batched'\]"):
        RunConfig("ars", n_timesteps=10, vec_env="dummy")


def test_settings_given_in_agent_are_refused_by_name():
    """A setting inside ``agent`` is refused (it was silently dropped), naming every one."""
    from agents.config import RunConfig

    with pytest.raises(ValueError, match=r"\['n_timesteps', 'n_envs'\] in agent are project settings.*give them as fields"):
        RunConfig("ppo", n_timesteps=10, agent={"n_timesteps": 99, "n_envs": 4, "learning_rate": 1e-3})
    with pytest.raises(ValueError, match=r"\['n_timesteps'\] in agent are project settings"):
        RunConfig("ppo", agent={"n_timesteps": 99})
    assert RunConfig("ppo", n_timesteps=10, agent={"learning_rate": 1e-3}).agent["learning_rate"] == 1e-3


def _mutations(cfg):
    """Every way to change a configuration's held dicts and lists in place (each a callable)."""
    return {
        "agent[k]=": lambda: cfg.agent.__setitem__("learning_rate", 123),
        "agent.update": lambda: cfg.agent.update(learning_rate=123),
        "agent.pop": lambda: cfg.agent.pop("policy"),
        "agent.setdefault": lambda: cfg.agent.setdefault("gamma", 0.5),
        "del agent[k]": lambda: cfg.agent.__delitem__("policy"),
        "agent |=": lambda: cfg.agent.__ior__({"gamma": 0.5}),
        "policy_kwargs[k]=": lambda: cfg.agent["policy_kwargs"].__setitem__("log_std_init", 9.0),
        "net_arch.append": lambda: cfg.agent["policy_kwargs"]["net_arch"].append(7),
        "net_arch[0]=": lambda: cfg.agent["policy_kwargs"]["net_arch"].__setitem__(0, 7),
        "env_kwargs[k]=": lambda: cfg.env_kwargs.__setitem__("maneuver", "roll20"),
        "env_kwargs nested": lambda: cfg.env_kwargs["nested"].__setitem__("a", 2),
        "normalize[k]=": lambda: cfg.normalize.__setitem__("norm_obs", False),
        "base_kwargs[k]=": lambda: cfg.residual.base_kwargs.__setitem__("q", 1),
        "scale[0]=": lambda: cfg.residual.scale.__setitem__(0, 0.9),
        "scale +=": lambda: cfg.residual.scale.__iadd__([0.9]),
    }


def test_the_type_is_deeply_read_only():
    """A configuration's dicts and lists cannot be changed in place (each mutation a TypeError,
    the flat set, the file and the SB3 arguments as before); hyperparams() gives new plain
    containers; pickling, deepcopy and equality keep it; hashing is refused."""
    import copy
    import pickle

    import yaml

    from agents.config import RunConfig

    hp = {"n_timesteps": 10, "learning_rate": 1e-3, "policy_kwargs": {"net_arch": [8, 8], "log_std_init": -1.0},
          "normalize": {"norm_obs": True, "norm_reward": False}, "env_kwargs": {"nested": {"a": 1}},
          "residual": {"base": "lqr", "scale": [0.1, 0.2, 0.3, 0.4], "base_kwargs": {"q": 2}}}
    cfg = RunConfig.from_hyperparams(hp, "ppo")
    before = (cfg.hyperparams(), cfg.to_document("scole_gym/OrbitSlew-v0"), cfg.sb3_kwargs())
    for name, mutate in _mutations(cfg).items():
        with pytest.raises(TypeError, match="frozen"):
            mutate()
        assert (cfg.hyperparams(), cfg.to_document("scole_gym/OrbitSlew-v0"), cfg.sb3_kwargs()) == before, name
    flat = cfg.hyperparams()
    assert type(flat["policy_kwargs"]) is dict and type(flat["policy_kwargs"]["net_arch"]) is list
    assert type(flat["residual"]["scale"]) is list and type(flat["env_kwargs"]["nested"]) is dict
    flat["policy_kwargs"]["net_arch"].append(7)
    assert cfg.hyperparams() == before[0]
    yaml.safe_dump(cfg.to_document("scole_gym/OrbitSlew-v0"))  # plain containers: the safe dumper takes them
    for again in (pickle.loads(pickle.dumps(cfg)), copy.deepcopy(cfg), copy.copy(cfg)):
        assert again == cfg and again.hyperparams() == before[0]
        with pytest.raises(TypeError, match="frozen"):
            again.agent["policy_kwargs"]["net_arch"].append(7)
    with pytest.raises(TypeError, match="unhashable"):
        hash(cfg)
    with pytest.raises(TypeError, match="unhashable"):
        hash(cfg.residual)
    import agents.hyperparams as H

    student = RunConfig.load("scole_gym/OrbitSlew-v0", "ppo", os.path.join(H.DEFAULT_HYPERPARAMS_DIR, "student", "OrbitSlew-v0_ppo.yml"))
    flat = student.hyperparams()
    for mutate in (lambda: student.student.__setitem__("epochs", 99), lambda: student.student["teacher"].__setitem__("episodes", 1)):
        with pytest.raises(TypeError, match="frozen"):
            mutate()
    assert student.hyperparams() == flat and type(flat["student"]) is dict


def test_unknown_keys_are_refused_by_name():
    from agents.config import RunConfig

    with pytest.raises(ValueError, match=r"unknown key\(s\) \['gamma'\] for ARS"):
        RunConfig.from_hyperparams({"n_timesteps": 10, "gamma": 0.9}, "ars")
    doc = {"scole_gym/OrbitSlew-v0": {"n_timesteps": 10}, "train.py": {"evaluation": {}}}
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['evaluation'\] in the 'train.py' section; allowed: \['vec_env'"):
        RunConfig.from_document(doc, "scole_gym/OrbitSlew-v0", "ppo")
    with pytest.raises(ValueError, match=r"unknown override\(s\) \['timestep'\]; allowed: \['env_kwargs'"):
        RunConfig("ppo", n_timesteps=10).with_overrides(timestep=5)


def test_overrides_go_through_the_rules():
    from agents.config import RunConfig
    from scole_gym.validation import UserError

    cfg = RunConfig.from_hyperparams({"n_timesteps": 10, "eval": {"every": 100}, "checkpoint_every": 100,
                                      "residual": {"base": "lqr", "scale": 0.2}}, "ppo")
    moved = cfg.with_overrides(eval_every=50, timesteps=20, env_kwargs={"maneuver": "roll20"}, eval_seed=7)
    assert (moved.eval.every, moved.checkpoint_every, moved.n_timesteps, moved.eval.seed) == (50, 50, 20, 7)
    assert moved.env_kwargs == {"maneuver": "roll20"} and cfg.env_kwargs == {}
    assert cfg.with_overrides(eval_every=50, resumed=True).checkpoint_every == 100  # a resumed run keeps its checkpoints
    assert cfg.with_overrides(residual="none").residual.as_dict() == {"base": None, "scale": 1.0, "base_kwargs": {}}
    assert cfg.with_overrides(residual="time-optimal").residual.scale == 0.2
    assert cfg.with_overrides(settings={"policy_kwargs.log_std_init": -1.0}).agent["policy_kwargs"] == {"log_std_init": -1.0}
    with pytest.raises(UserError, match=r"--residual cannot change on --resume \(the run's base is lqr\)"):
        cfg.with_overrides(residual="none", resumed=True)
    with pytest.raises(ValueError, match=r"n_envs=0 is not allowed"):
        cfg.with_overrides(n_envs=0)


def test_train_py_flags_and_train_options_are_the_configurations_overrides():
    import dataclasses

    import train
    from agents.config import OVERRIDES
    from agents.training_options import OVERRIDE_FIELDS, TrainOptions

    assert OVERRIDE_FIELDS == ("env_kwargs", "residual", "residual_scale", "timesteps", "n_envs", "eval_every", "eval_episodes",
                               "checkpoint_every", "max_minutes", "eval_env_kwargs")  # (main's train.py flags that changed a
    # set, the wall-clock budget's and the evaluations' env options' (branch rows))
    assert set(OVERRIDE_FIELDS) <= {f.name for f in dataclasses.fields(TrainOptions)}
    parser = train.build_parser()
    text, parsed = parser.format_help(), vars(parser.parse_args([]))
    flowing = " ".join(text.split())  # (argparse wraps the help text)
    for name in OVERRIDE_FIELDS:
        assert OVERRIDES[name][0] in text and name in parsed, name
        assert OVERRIDES[name][1] in flowing, name  # each flag's help is its override's
    args = parser.parse_args(["--eval-every", "500", "--residual", "none", "--env-kwargs", '{"maneuver": "roll20"}'])
    assert train.options(args).overrides() == {**dict.fromkeys(OVERRIDE_FIELDS), "eval_every": 500, "residual": "none",
                                               "env_kwargs": {"maneuver": "roll20"}}


def _literals(path):
    """``(value, line)`` of the constants of the source file ``path`` but its docstrings."""
    import ast

    with open(path) as f:
        tree = ast.parse(f.read())
    docstrings = {id(node.body[0].value) for node in ast.walk(tree)
                  if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body
                  and isinstance(node.body[0], ast.Expr) and isinstance(node.body[0].value, ast.Constant)}
    return [(node.value, node.lineno) for node in ast.walk(tree) if isinstance(node, ast.Constant) and id(node) not in docstrings]


def test_each_default_is_written_once_in_agents():
    """The observation transform's default ("asinh"), the residual scale's (0.1) and the periodic
    evaluation's (50,000 steps, seed 1000) appear once in agents/ (the shaping's 0.1 is its own
    weight); the functions that take them as defaults take those values."""
    import glob
    import inspect

    import agents
    from agents.batched import BatchedVecEnv
    from agents.callbacks import EvalCallback
    from agents.config import EVAL_DEFAULTS, RunConfig
    from agents.factory import make_env
    from agents.report import compare
    from agents.residual import DEFAULT_RESIDUAL_SCALE, ResidualWrapper
    from agents.wrappers import DEFAULT_OBSERVATION_TRANSFORM

    root = os.path.dirname(os.path.abspath(agents.__file__))
    where = {}
    for path in sorted(glob.glob(os.path.join(root, "**", "*.py"), recursive=True)):
        for value, line in _literals(path):
            if (type(value), value) in ((str, "asinh"), (int, 50_000), (int, 1000), (float, 0.1)):
                where.setdefault(repr(value), []).append(f"{os.path.relpath(path, root)}:{line}")
    assert {k: [p.split(":")[0] for p in v] for k, v in where.items()} == {
        "'asinh'": ["wrappers.py"], "50000": ["config.py"], "1000": ["config.py"], "0.1": ["residual.py", "shaping.py"]}, where
    assert inspect.signature(EvalCallback).parameters["seed"].default == EVAL_DEFAULTS["seed"]
    assert inspect.signature(compare).parameters["episodes"].default == EVAL_DEFAULTS["episodes"]
    assert inspect.signature(ResidualWrapper).parameters["scale"].default == DEFAULT_RESIDUAL_SCALE
    for func in (BatchedVecEnv, make_env):
        assert inspect.signature(func).parameters["observation_transform"].default == DEFAULT_OBSERVATION_TRANSFORM
    assert RunConfig("ppo", n_timesteps=1).observation_transform == DEFAULT_OBSERVATION_TRANSFORM


def test_train_run_takes_a_run_config_and_passes_it_on(tmp_path):
    """A RunConfig given as TrainOptions(hyperparams=...) is the run's (its algorithm the default
    one), its overrides applied once; the run's hyperparams.yml reads back as it; one for another
    algorithm is a user error before anything is written."""
    from agents.config import RunConfig
    from agents.training import TrainOptions, UserError, train_run
    from tests.tiny_config import ENV_ID, PPO_HP

    cfg = RunConfig.from_hyperparams(PPO_HP, "ppo")
    opts = dict(env=ENV_ID, progress=False, plots=False, baselines=False, verbose=0, final_episodes=1,
                final_dynamics="perturbation")
    res = train_run(TrainOptions(hyperparams=cfg, out=str(tmp_path / "run"), timesteps=128, **opts))
    assert res["run_config"] == cfg.with_overrides(timesteps=128) and res["num_timesteps"] == 128
    assert res["hyperparams"] == res["run_config"].hyperparams()
    import agents

    assert agents.RunDirectory(tmp_path / "run").read_run_config(ENV_ID, "ppo") == res["run_config"]
    with pytest.raises(UserError, match=r"--hyperparams: the configuration is ppo's, not sac's"):
        train_run(TrainOptions(hyperparams=cfg, algo="sac", out=str(tmp_path / "sac"), **opts))
    assert not (tmp_path / "sac").exists()


def test_train_runs_steps_receive_the_one_run_config(tmp_path, monkeypatch):
    """The run's one RunConfig (the object train_run returns as run_config) is what the factory
    builds the env and the model from and what the final table reads; the TrainingRun that the
    steps share holds no flat set (its hp is refused, read or written)."""
    import agents.factory as factory
    import agents.training as training
    from agents.config import RunConfig
    from agents.training import TrainOptions, train_run
    from tests.tiny_config import ENV_ID, PPO_HP

    seen = {}

    def spy(name, func):
        def wrapper(*args, **kwargs):
            seen.setdefault(name, []).append(args)
            return func(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(factory, "make_vec_env", spy("make_vec_env", factory.make_vec_env))
    monkeypatch.setattr(factory, "make_agent", spy("make_agent", factory.make_agent))
    monkeypatch.setattr(training, "report", spy("report", training.report))
    res = train_run(TrainOptions(hyperparams=dict(PPO_HP), env=ENV_ID, out=str(tmp_path / "run"), timesteps=128, progress=False,
                                 plots=False, baselines=False, verbose=0, final_episodes=1, final_dynamics="perturbation"))
    config = res["run_config"]
    assert isinstance(config, RunConfig) and config.n_timesteps == 128
    [(_, venv_config)] = [args for args in seen["make_vec_env"]]
    [(_, _, agent_config)] = [args for args in seen["make_agent"]]
    [(r,)] = seen["report"]
    assert venv_config is config and agent_config is config and r.config is config
    assert not hasattr(r, "hp") and "hp" not in vars(r)
    with pytest.raises(AttributeError, match="TrainingRun has no flat set hp"):
        r.hp = config.hyperparams()


def test_default_algo_takes_a_path_a_dict_or_a_run_config():
    from agents.config import RunConfig
    from agents.training_options import default_algo
    from scole_gym.validation import UserError

    assert default_algo(RunConfig("sac", n_timesteps=10, agent={"buffer_size": 100})) == "sac"
    assert (default_algo({"n_timesteps": 10}), default_algo("x/OrbitSlew-v0_ars.yml"), default_algo(None)) == ("ppo", "ars", "ars")
    for bad, name in ((3, "int"), (["a.yml"], "list"), (object(), "object")):
        with pytest.raises(UserError, match=rf"--hyperparams: got a value of type {name}; allowed: a path, a dict .*RunConfig"):
            default_algo(bad)


def test_a_resumed_runs_scale_change_names_both_scales():
    from agents.config import RunConfig
    from scole_gym.validation import UserError

    cfg = RunConfig.from_hyperparams({"n_timesteps": 10, "residual": {"base": "lqr", "scale": 0.2}}, "ppo")
    with pytest.raises(UserError, match=r"--residual-scale cannot change on --resume \(the run's scale is 0.2, given 0.5\)"):
        cfg.with_overrides(residual_scale=0.5, resumed=True)
    assert cfg.with_overrides(residual_scale=0.2, resumed=True) == cfg


def test_a_sweep_attempt_records_resumption_before_its_configuration_fails(tmp_path):
    """A trial whose search values are refused still has ``resumed_train_run`` in its attempt."""
    from agents.sweeps import driver

    job = {"hyperparams": {"n_timesteps": 10}, "algo": "ppo"}
    attempt = {}
    with pytest.raises(RuntimeError, match=r"--hyperparams: .*n_timesteps=0 is not allowed"):
        driver._train(job, 0, {"n_timesteps": 0}, str(tmp_path), attempt, [])
    assert attempt == {"resumed_train_run": False}


def test_the_default_policy_is_written_once():
    """The rule "ARS: LinearPolicy, else MlpPolicy" is agents.config_rules.default_policy's alone
    (the factory's fallback takes it too)."""
    import glob

    import agents
    from agents.config_rules import default_policy

    root = os.path.dirname(os.path.abspath(agents.__file__))
    rule = '"LinearPolicy" if algo == "ars" else "MlpPolicy"'
    where = [os.path.relpath(p, root) for p in sorted(glob.glob(os.path.join(root, "**", "*.py"), recursive=True))
             for line in open(p) if rule in line]
    assert where == ["config_rules.py"], where
    assert (default_policy("ars"), default_policy("ppo"), default_policy("sac")) == ("LinearPolicy", "MlpPolicy", "MlpPolicy")


def test_a_files_transform_wrapper_must_be_its_observation_transform():
    """``env_wrapper`` may end in the observation transform's wrapper (what rl-zoo3 applies): it
    is taken off, and must be the set's ``observation_transform``; the residual is the entry before."""
    from agents.hyperparams import validate_hyperparams

    residual = {"agents.residual.ResidualWrapper": {"base_controller": "lqr", "scale": 0.1}}
    hp = {"n_timesteps": 1, "env_wrapper": [residual, "scole_gym.wrappers.AsinhObservation"]}
    out = validate_hyperparams(hp, "ppo")
    assert out["observation_transform"] == "asinh" and out["residual"]["base"] == "lqr" and "env_wrapper" not in out
    assert out == validate_hyperparams({"n_timesteps": 1, "env_wrapper": [residual]}, "ppo")
    with pytest.raises(ValueError, match=r"env_wrapper's scole_gym.wrappers.AsinhObservation is observation_transform: asinh, not the "
                                         r"set's 'linear'; allowed: scole_gym.wrappers.AsinhRoundTrip"):
        validate_hyperparams({**hp, "observation_transform": "linear"}, "ppo")
    pure = validate_hyperparams({"n_timesteps": 1, "env_wrapper": ["scole_gym.wrappers.AsinhRoundTrip"], "observation_transform": "linear"},
                                "ppo")
    assert pure["residual"]["base"] is None and pure["observation_transform"] == "linear"
    with pytest.raises(ValueError, match=r"env_wrapper must name one wrapper"):
        validate_hyperparams({"n_timesteps": 1, "env_wrapper": [residual, residual, "scole_gym.wrappers.AsinhObservation"]}, "ppo")
    # a transform's wrapper elsewhere than last: the refusal says where it goes
    for wrapper in (["scole_gym.wrappers.AsinhObservation", residual],
                    [residual, "scole_gym.wrappers.AsinhRoundTrip", "scole_gym.wrappers.AsinhObservation"]):
        with pytest.raises(ValueError, match=r"env_wrapper's scole_gym.wrappers.Asinh(Observation|RoundTrip) goes last, after "
                                             r"agents.residual.ResidualWrapper"):
            validate_hyperparams({"n_timesteps": 1, "env_wrapper": wrapper}, "ppo")
