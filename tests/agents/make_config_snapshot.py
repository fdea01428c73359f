"""Write tests/agents/data/hyperparams_snapshot.json: what ``agents.hyperparams`` makes of every
shipped hyperparameter file (the validated set, its key order, the file layout it writes back as
``hyperparams.yml``, its SB3 arguments) and of the sets of tests/agents/hyperparams_cases.py (the
validated set, or the error's type and message).  Made once from main's code at 3adac6f, before
the configuration type (agents/config.py); tests/agents/test_config.py compares the current code
with it.  ``PYTHONPATH=. python tests/agents/make_config_snapshot.py OUT.json``."""

import glob
import json
import os
import sys

import yaml

import agents.hyperparams as H
from tests.agents.hyperparams_cases import BAD, GOOD


def tag(v):
    """``v`` as JSON with its tuples marked (``{"__tuple__": [...]}``), so that a tuple turned list shows."""
    if isinstance(v, tuple):
        return {"__tuple__": [tag(x) for x in v]}
    if isinstance(v, list):
        return [tag(x) for x in v]
    if isinstance(v, dict):
        return {str(k): tag(x) for k, x in v.items()}
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    raise TypeError(f"{type(v)} in a hyperparameter set")


def shipped_files():
    """``{path relative to the shipped folder: (env_id, algo)}`` of every shipped file."""
    root = H.DEFAULT_HYPERPARAMS_DIR
    out = {}
    for p in sorted(glob.glob(os.path.join(root, "*.yml")) + glob.glob(os.path.join(root, "*", "*.yml"))):
        env, algo = os.path.basename(p)[: -len(".yml")].rsplit("_", 1)
        out[os.path.relpath(p, root)] = ("scole_gym/" + env, algo)
    return out


def file_record(env_id, hp):
    """What the snapshot holds of a validated set ``hp`` of a file for ``env_id``."""
    sb3 = {k: v for k, v in H.sb3_kwargs(hp).items() if not callable(v) and k != "policy_kwargs"}
    return {"hyperparams": tag(hp), "keys": list(hp), "hyperparams_yml": yaml.safe_dump(H.to_file_document(env_id, hp), sort_keys=False),
            "sb3_kwargs": tag(sb3)}


def case_record(algo, hp):
    """The validated set of a case, or its error's type and message."""
    try:
        out = H.validate_hyperparams(hp, algo)
    except Exception as exc:  # noqa: BLE001 (recorded, whatever it is)
        return {"error": type(exc).__name__, "message": str(exc)}
    return {"hyperparams": tag(out), "keys": list(out)}


def snapshot():
    """The whole snapshot (a JSON-serializable dict)."""
    files = {}
    for rel, (env_id, algo) in shipped_files().items():
        path = os.path.join(H.DEFAULT_HYPERPARAMS_DIR, rel)
        files[rel] = {"env_id": env_id, "algo": algo, **file_record(env_id, H.load_hyperparams(env_id, algo, path))}
    cases = {name: case_record(algo, hp) for name, algo, hp in GOOD + BAD}
    return {"files": files, "cases": cases}


if __name__ == "__main__":
    with open(sys.argv[1], "w") as f:
        json.dump(snapshot(), f, indent=1, sort_keys=True)
