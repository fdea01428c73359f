"""scole_gym.caching: the bounded first-in-first-out caches of the models and the bounds; make_model's
cache of models, of which only the newest keep their perturbation models."""

from scole_gym.caching import fifo_get, fifo_put


def test_fifo_keeps_maxsize_entries_and_drops_the_first_inserted():
    cache, built = {}, []

    def build(k):
        built.append(k)
        return k * 10

    for k in (1, 2, 3):
        assert fifo_get(cache, k, lambda k=k: build(k), 3) == k * 10
    assert fifo_get(cache, 1, lambda: build(-1), 3) == 10 and built == [1, 2, 3]  # a hit builds nothing
    assert fifo_get(cache, 4, lambda: build(4), 3) == 40
    # first in, first out: key 1 goes although it was just read (not least recently used)
    assert list(cache) == [2, 3, 4]
    fifo_put(cache, 3, 33, 3)  # a key already held is replaced in place, nothing dropped
    assert cache == {2: 20, 3: 33, 4: 40}


def test_a_build_that_fills_the_same_cache_has_its_entries_in_first():
    cache = {}
    fifo_get(cache, "outer", lambda: fifo_get(cache, "inner", lambda: 1, 2) + 1, 2)
    assert list(cache) == ["inner", "outer"] and cache["outer"] == 2


def test_the_model_cache_keeps_the_models_and_only_the_newest_keep_their_maps(monkeypatch):
    """make_model's cache holds many models (a hit is the same object, no eigenproblem solved
    again) but only the newest _MODELS_WITH_MAPS inserted keep their perturbation models: the
    one pushed past them drops its own, and builds them again when asked (the same maps)."""
    import numpy as np

    from scole_gym.physics import model as M

    monkeypatch.setattr(M, "_MODEL_CACHE", {})
    monkeypatch.setattr(M, "_MODELS_WITH_MAPS", 2)

    def variant(i):
        return M.make_model("orbit", n_modes=2, mast_gj=1.6e7 * (1 + 1e-3 * i))

    first_model = variant(0)
    man = first_model.maneuver("roll20")
    first = first_model.perturbation(man, 0.1, 1.0)
    second = variant(1).perturbation(man, 0.1, 1.0)
    assert variant(0).stored_perturbation(man, 0.1, 1.0) is first  # two models: both keep theirs
    newest = variant(2)  # the first is pushed past the newest two
    assert variant(0) is first_model  # still cached: the same object
    assert first_model.stored_perturbation(man, 0.1, 1.0) is None  # its maps dropped
    assert variant(1).stored_perturbation(man, 0.1, 1.0) is second and newest.stored_perturbation(man, 0.1, 1.0) is None
    again = first_model.perturbation(man, 0.1, 1.0)
    assert again is not first and np.array_equal(again.Phi, first.Phi) and np.array_equal(again.c, first.c)
    assert len(M._MODEL_CACHE) == 3
