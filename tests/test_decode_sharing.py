"""Sharing work between the methods of one (task, seed): the CLIPort-style policy's memo and the
decoding cache give the same choices as computing everything afresh, and compute less."""

from __future__ import annotations

import numpy as np
import pytest

from uanb.evaluate import Decoder, greedy, ua
from uanb.evaluate.decoding import DecodeCache
from uanb.sim.camera import PICK_GRID, PLACE_GRID


def _obs(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    return {"color": rng.integers(0, 255, (320, 160, 3), dtype=np.uint8),
            "height": rng.uniform(0, 0.1, (320, 160)).astype(np.float32),
            "instruction": "put the red block on the lightest brown block"}


@pytest.fixture(scope="module")
def policies():
    torch = pytest.importorskip("torch", reason="the heads extra (torch) is not installed")
    from uanb.heads.cliport import CLIPortHead, CLIPortPolicy

    torch.set_num_threads(1)
    head = CLIPortHead(seed=0)
    return CLIPortPolicy(head, memo=False), CLIPortPolicy(head)


def test_the_memo_returns_what_a_fresh_pass_gives_read_only_and_forgets_at_a_new_seed(policies, monkeypatch):
    plain, memo = policies
    obs = _obs(0)
    reference = plain.pick_logits(obs)
    reference_place = plain.place_logits(obs, (100, 50))
    memo.begin_episode("t", 1)
    runs = []
    real = memo.head.pick_logits
    monkeypatch.setattr(memo.head, "pick_logits", lambda *a: runs.append(1) or real(*a))
    first = memo.pick_logits(obs)
    again = memo.pick_logits({k: (v.copy() if hasattr(v, "copy") else v) for k, v in obs.items()})
    assert again is first and len(runs) == 1  # equal bytes, not the same objects, hit the memo
    np.testing.assert_array_equal(first, reference)
    with pytest.raises(ValueError):
        first[0, 0] = 0.0
    other = _obs(1)
    assert memo.pick_logits(other) is not first and len(runs) == 2  # another state, another pass
    memo.begin_episode("t", 1)  # another method on the same seed keeps the memo
    assert memo.pick_logits(obs) is first and len(runs) == 2
    memo.begin_episode("t", 2)
    assert memo.pick_logits(obs) is not first and len(runs) == 3
    place = memo.place_logits(obs, (100, 50))
    assert memo.place_logits(obs, (100, 50)) is place and memo.place_logits(obs, (101, 50)) is not place
    np.testing.assert_array_equal(place, reference_place)


def test_the_memo_keeps_at_most_memo_places_place_maps(policies):
    _, memo = policies
    memo.begin_episode("t", 9)
    obs = _obs(3)
    for col in range(memo.memo_places + 3):
        memo.place_logits(obs, (100, col))
    assert sum(k[0] == "place" for k in memo._memo) == memo.memo_places


def test_a_shared_decode_cache_gives_the_same_choices_and_softmaxes_each_array_once(monkeypatch):
    from uanb.evaluate import decoding

    rng = np.random.default_rng(5)
    pick = rng.normal(scale=3, size=PICK_GRID.shape).astype(np.float32)
    place = rng.normal(scale=3, size=PLACE_GRID.shape).astype(np.float32)
    temps = {"pick": 1.7, "place": 0.8}
    methods = [greedy(), ua(0.016, heads=("pick",)), ua(0.016), ua(0.016, calibrated=False), greedy()]
    fresh = []
    for m in methods:
        d = Decoder(m, temps)
        fresh.append((d.choose("pick", pick, PICK_GRID), d.choose("place", place, PLACE_GRID)))
    calls = []
    real = decoding.apply_temperature
    monkeypatch.setattr(decoding, "apply_temperature", lambda *a, **k: calls.append(a[1]) or real(*a, **k))
    cache = DecodeCache()
    shared = []
    for m in methods:
        d = Decoder(m, temps, cache=cache)
        shared.append((d.choose("pick", pick, PICK_GRID), d.choose("place", place, PLACE_GRID)))
    assert shared == fresh  # HeadChoice equality: index, greedy index, T, confidence, entropy, mass
    assert sorted(calls) == sorted([1.7, 0.8, 1.0, 1.0])  # one softmax per (array, T)
    # another array with the same values is another entry (identity, not value, is the key)
    d = Decoder(greedy(), temps, cache=cache)
    d.choose("pick", pick.copy(), PICK_GRID)
    assert len(calls) == 5


def test_the_authors_probability_division_is_its_own_distribution_and_cache_entry():
    """softmax(softmax(z) / T) ≠ softmax(z / T): a decoder of the authors' variant and one of the
    paper's calibrated model see different p̃ from the same logits, even through one cache."""
    from uanb.calibration import apply_temperature, divide_probabilities
    from uanb.evaluate import sparse
    from uanb.evaluate.decoding import DecodeCache, Decoder
    from uanb.geometry import Grid

    rng = np.random.default_rng(0)
    z = (3.0 * rng.standard_normal((12, 12, 12))).astype(np.float32)
    grid = Grid(shape=(12, 12, 12))
    paper = sparse(2.0, calibrated=True, search_size=6, search_step=1, name="paper")
    authors = sparse(2.0, divide_probabilities=True, search_size=6, search_step=1, name="authors")
    assert authors.divides_probabilities and authors.uses_fitted_temperatures
    assert not paper.divides_probabilities
    cache = DecodeCache()
    temps = {"t": 2.0}
    a = Decoder(paper, temps, keep=True, cache=cache).choose("t", z, grid)
    b = Decoder(authors, temps, keep=True, cache=cache).choose("t", z, grid)
    np.testing.assert_allclose(a.probs, apply_temperature(z, 2.0, event_ndim=3), rtol=1e-5)
    np.testing.assert_allclose(b.probs, divide_probabilities(z, 2.0, event_ndim=3), rtol=1e-5)
    # inputs of the second softmax lie in [0, 1/T]: the ratio of any two probabilities is at most e^(1/T)
    assert b.probs.max() / b.probs.min() <= np.exp(0.5) * (1 + 1e-5)
    assert a.greedy_index == b.greedy_index  # the argmax is the same
    assert b.entropy > a.entropy
    with pytest.raises(ValueError, match="needs the fitted temperatures"):
        sparse(2.0, calibrated=False, divide_probabilities=True)
