"""Write tests/agents/data/hyperparams_snapshot.json: what ``agents.hyperparams`` makes of every
shipped hyperparameter file (the validated set, its key order, the file layout it writes back as
``hyperparams.yml``, its SB3 arguments) and of the sets of tests/agents/hyperparams_cases.py (the
validated set, or the error's type and message), every value tagged with its type (:func:`tag`)
and the record stamped with the commit of the code it ran on (``commit``).  Made from main's code
at 0a4f338, before the configuration type (agents/config.py); tests/agents/test_config.py
compares the current code with it (and refuses a record made from another commit).
``PYTHONPATH=<tree> python tests/agents/make_config_snapshot.py OUT.json``, the tree the code's."""

import glob
import json
import os
import subprocess
import sys

import yaml

import agents.hyperparams as H
from tests.agents.hyperparams_cases import BAD, GOOD


#: the scalar types a set holds, by the name :func:`tag` writes (bool before int: a bool is an int)
SCALARS = (("None", type(None)), ("bool", bool), ("int", int), ("float", float), ("str", str))


def tag(v):
    """``v`` as JSON with every value's type written beside it, so that none is taken for
    another (1, 1.0 and True; a tuple and a list): a scalar ``{"int": 1}``, a sequence
    ``{"list": [...]}`` or ``{"tuple": [...]}``, a mapping ``{"dict": {key: ...}}``."""
    if isinstance(v, tuple):
        return {"tuple": [tag(x) for x in v]}
    if isinstance(v, list):
        return {"list": [tag(x) for x in v]}
    if isinstance(v, dict):
        return {"dict": {str(k): tag(x) for k, x in v.items()}}
    for name, cls in SCALARS:
        if isinstance(v, cls):
            return {name: v}
    raise TypeError(f"{type(v)} in a hyperparameter set")


def source_commit(path):
    """``git rev-parse HEAD`` of the tree that holds ``path`` (the code a record is made from)."""
    return subprocess.run(["git", "-C", os.path.dirname(os.path.abspath(path)), "rev-parse", "HEAD"], check=True,
                          capture_output=True, text=True).stdout.strip()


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
    return {"commit": source_commit(H.__file__), "files": files, "cases": cases}


if __name__ == "__main__":
    with open(sys.argv[1], "w") as f:
        json.dump(snapshot(), f, indent=1, sort_keys=True)
