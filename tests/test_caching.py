"""scole_gym.caching: the bounded first-in-first-out caches of the models and the bounds."""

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
