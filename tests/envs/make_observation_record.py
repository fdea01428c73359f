"""Write tests/envs/data/observation_record.json: the digests of every observation of the episodes of
tests/envs/observation_cases.py as main's code at e1aff98 made them, when the env itself observed
``asinh(value / scale) / asinh(1000)`` (float32) and ``observation_transform: linear`` undid it
(``agents.wrappers.linear_observation``).  tests/envs/test_observation_units.py flies the same
episodes on the new code -- the env observing linear units, :class:`scole_gym.wrappers.AsinhObservation`
over it -- and compares.  It refuses to run on any code but e1aff98's (a clean tree at that commit):
the record is of that code, not of whatever the tree holds now.

It also records :func:`~tests.envs.observation_cases.arithmetic_probe` and every
``SAMPLE_EVERY``-th observation as numbers: where another machine's arithmetic differs (the probe),
the test compares the numbers to a tolerance instead of the digests.

``PYTHONPATH=<tree at e1aff98> python tests/envs/make_observation_record.py OUT.json``"""

import json
import os
import subprocess
import sys

import gymnasium as gym

import scole_gym  # noqa: F401  (registers the ids)
from tests.envs.observation_cases import CASES, arithmetic_probe, fly

#: the commit whose code the record is of
SOURCE_COMMIT = "e1aff98"


def source_commit():
    """The commit of the tree that holds scole_gym, refused unless it is :data:`SOURCE_COMMIT`
    and clean (tracked files unchanged)."""
    tree = os.path.dirname(os.path.dirname(os.path.abspath(scole_gym.__file__)))
    head = subprocess.run(["git", "-C", tree, "rev-parse", "HEAD"], check=True, capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "-C", tree, "status", "--porcelain", "--untracked-files=no"], check=True, capture_output=True,
                           text=True).stdout.strip()
    if not head.startswith(SOURCE_COMMIT) or dirty:
        sys.exit(f"make_observation_record.py records the code of {SOURCE_COMMIT} (a clean tree); this tree is at {head[:7]}"
                 f"{' with changes' if dirty else ''}: check out {SOURCE_COMMIT} to make the record")
    return head


def make_old(case):
    """The env of ``case`` on e1aff98's code (the env's own observation was the asinh one)."""
    name, kind, env_id, kw, n, steps, extra = case
    if kind == "single":
        return gym.make(env_id, **kw)
    if kind == "vector":
        return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    if kind == "batched":
        from agents.batched import BatchedVecEnv

        return BatchedVecEnv(env_id, n, kw, observation_transform=extra["transform"])
    from agents.factory import make_env

    return make_env(env_id, kw, extra.get("residual"), observation_transform=extra["transform"], past_actions=extra.get("past_actions", 0),
                    frame_stack=extra.get("frame_stack", 1))


if __name__ == "__main__":
    commit = source_commit()
    cases, samples = {}, {}
    for case in CASES:
        samples[case[0]] = []
        cases[case[0]] = fly(make_old, case, samples=samples[case[0]])
    record = {"commit": commit, "probe": arithmetic_probe(), "cases": cases, "samples": samples}
    with open(sys.argv[1], "w") as f:
        json.dump(record, f, indent=0, sort_keys=True)
