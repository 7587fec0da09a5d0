"""The CLIPort-style head: grid shapes, pick-dependent place maps, language, determinism, policy."""

from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from uanb.heads.cliport import (  # noqa: E402
    CLIPortHead,
    CLIPortPolicy,
    correlate_conv,
    correlate_fft,
    obs_to_tensor,
    rotate,
    rotation_thetas,
    state_dict_sha256,
)
from uanb.heads.language import UNK, Tokenizer, template_instructions  # noqa: E402

H, W, BINS = 320, 160, 36
TEXT = "put the red block on the lightest brown block"


def synthetic_obs(seed: int = 0, text: str = TEXT) -> dict:
    rng = np.random.default_rng(seed)
    height = np.zeros((H, W), np.float32)
    height[100:113, 40:53] = 0.04  # one 4 cm block
    height[200:213, 90:103] = 0.04
    color = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    return {"color": color, "height": height, "instruction": text}


@pytest.fixture(scope="module")
def head() -> CLIPortHead:
    return CLIPortHead(seed=0).eval()


@pytest.fixture(scope="module")
def policy(head) -> CLIPortPolicy:
    return CLIPortPolicy(head)


def test_both_heads_give_finite_float_logits_on_their_grids(head, policy):
    x = torch.cat([obs_to_tensor(synthetic_obs(0)), obs_to_tensor(synthetic_obs(1))])
    assert x.shape == (2, 6, H, W) and x.dtype == torch.float32
    with torch.no_grad():
        pick = head.pick_logits(x, TEXT)
        place = head.place_logits(x, [TEXT, "put the blue block on the middle brown block"],
                                  [(100, 40), (0, 0)])
    assert pick.shape == (2, H, W) and place.shape == (2, BINS, H, W)
    assert pick.dtype == place.dtype == torch.float32
    assert torch.isfinite(pick).all() and torch.isfinite(place).all()
    obs = synthetic_obs(0)
    p, q = policy.pick_logits(obs), policy.place_logits(obs, (106, 46))
    assert p.shape == (H, W) and q.shape == (BINS, H, W)
    assert p.dtype == q.dtype == np.float32 and np.isfinite(q).all()


def test_place_map_depends_on_the_pick_pixel_even_at_the_border(policy):
    obs = synthetic_obs(0)
    on_block = policy.place_logits(obs, (106, 46))
    on_table = policy.place_logits(obs, (260, 20))
    corner = policy.place_logits(obs, (0, W - 1))  # crop half outside the image (zero padded)
    for a, b in [(on_block, on_table), (on_block, corner)]:
        assert np.isfinite(b).all()
        assert np.abs(a - b).max() > 1e-4


def test_instruction_changes_both_heads(policy):
    a, b = synthetic_obs(0, TEXT), synthetic_obs(0, "put the blue block on the darkest brown block")
    assert np.abs(policy.pick_logits(a) - policy.pick_logits(b)).max() > 1e-5
    assert np.abs(policy.place_logits(a, (106, 46)) - policy.place_logits(b, (106, 46))).max() > 1e-5


def test_bf16_autocast_stays_close_to_fp32(head):
    obs = synthetic_obs(0)
    fp32, bf16 = CLIPortPolicy(head), CLIPortPolicy(head, bf16=True)
    a, b = fp32.pick_logits(obs), bf16.pick_logits(obs)
    assert b.dtype == np.float32 and np.isfinite(b).all()
    assert np.abs(a - b).max() < 0.05 * (np.abs(a).max() + 1e-6) + 1e-2


def test_tokenizer_round_trips_every_template_instruction_without_unknown_words():
    tok = Tokenizer()
    sentences = template_instructions()
    assert len(sentences) > 1000
    for s in sentences:
        ids = tok.encode(s)
        assert tok.unk_id not in ids, s
        assert tok.decode(ids) == s.lower()
    assert tok.encode("put the chartreuse block")[2] == tok.unk_id
    assert tok.decode(tok.encode("put the chartreuse block")) == f"put the {UNK} block"
    ids, lengths = tok.batch(["done stacking block pyramid.", TEXT])
    assert ids.shape == (2, len(tok.encode(TEXT))) and lengths.tolist() == [5, len(tok.encode(TEXT))]
    assert (ids[0, 5:] == tok.pad_id).all()


def test_padding_does_not_change_the_sentence_vector(head):
    short = "pack the mug in the brown box"
    with torch.no_grad():
        alone = head.language(short, 1)
        padded = head.language([short, TEXT + " and the blue and green blocks"], 2)[:1]
    assert torch.allclose(alone, padded, atol=1e-6)


def test_bidirectional_encoder_ignores_padding_and_reads_both_ends():
    from uanb.heads.language import TextEncoder

    tok = Tokenizer()
    enc = TextEncoder(len(tok), dim=64, kind="bigru").eval()
    short, long = "move the red ring", TEXT + " and the blue and green blocks"
    with torch.no_grad():
        alone = enc(*tok.batch([short]))
        padded = enc(*tok.batch([short, long]))[:1]
        # the backward half is the backward GRU's state after reading the real tokens in reverse
        ids = torch.tensor([tok.encode(short)[::-1]])
        weights = {k.removesuffix("_reverse"): v for k, v in enc.gru.state_dict().items() if k.endswith("_reverse")}
        backward = torch.nn.GRU(64, 32, batch_first=True)
        backward.load_state_dict(weights)
        _, h = backward(enc.embed(ids))
    assert alone.shape == (1, 64)
    assert torch.allclose(alone, padded, atol=1e-6)
    assert torch.allclose(alone[0, 32:], h[0, 0], atol=1e-6)


def test_text_encoder_kind_is_checked_and_enters_the_checkpoint_hash():
    from uanb.heads.language import TextEncoder

    with pytest.raises(ValueError, match="kind"):
        TextEncoder(10, kind="lstm")
    with pytest.raises(ValueError, match="even"):
        TextEncoder(10, dim=63, kind="bigru")
    a, b = CLIPortHead(seed=1), CLIPortHead(seed=1, text_encoder="bigru")
    assert a.architecture()["text_encoder"] == "gru" and b.architecture()["text_encoder"] == "bigru"
    assert state_dict_sha256(a) != state_dict_sha256(b)
    rebuilt = CLIPortHead(seed=1, **b.architecture())
    assert torch.equal(rebuilt.config, b.config)


def test_same_seed_gives_identical_weights_and_leaves_the_global_rng_alone():
    state = torch.get_rng_state()
    a, b, c = CLIPortHead(seed=3), CLIPortHead(seed=3), CLIPortHead(seed=4)
    assert torch.equal(torch.get_rng_state(), state)
    assert state_dict_sha256(a) == state_dict_sha256(b) != state_dict_sha256(c)
    assert all(torch.equal(x, y) for x, y in zip(a.state_dict().values(), b.state_dict().values()))
    n = sum(p.numel() for p in a.parameters())
    assert 2e5 < n < 2e6


def test_checkpoint_hash_is_the_sha256_of_the_weights_and_follows_them():
    from uanb.evaluate import Policy

    policy = CLIPortPolicy(CLIPortHead(seed=5))
    assert isinstance(policy, Policy)
    before = policy.checkpoint_hash
    assert len(before) == 64 and set(before) <= set("0123456789abcdef") and policy.synthetic is False
    assert before == state_dict_sha256(policy.head) == state_dict_sha256(CLIPortHead(seed=5))
    with torch.no_grad():
        next(policy.head.parameters())[0].add_(1.0)
    assert policy.checkpoint_hash != before
    assert state_dict_sha256(CLIPortHead(seed=5, place_scale=1)) != state_dict_sha256(CLIPortHead(seed=5))


def test_fft_correlation_equals_the_conv2d_reference():
    g = torch.Generator().manual_seed(0)
    key = torch.randn(2, 3, 40, 24, generator=g)
    kernels = torch.randn(2, 5, 3, 16, 16, generator=g)
    assert torch.allclose(correlate_fft(key, kernels), correlate_conv(key, kernels), atol=1e-3)


def test_rotation_bin_k_turns_crop_content_counterclockwise_in_world_xy():
    crop = torch.zeros(1, 1, 64, 64)
    crop[0, 0, 32, 48] = 1.0  # 16 px along +x (columns) from the centre
    turned = rotate(crop, rotation_thetas(BINS))
    r, c = np.unravel_index(int(turned[0, 9, 0].argmax()), (64, 64))  # bin 9 = +90°
    assert abs(r - 48) <= 1 and abs(c - 32) <= 1  # now 16 px along +y (rows)
    r, c = np.unravel_index(int(turned[0, 0, 0].argmax()), (64, 64))
    assert (r, c) == (32, 48)


@pytest.fixture(scope="module")
def env():
    sim = pytest.importorskip("uanb.sim", reason="the simulator extra (pybullet) is not installed")
    e = sim.make("stack-block-pyramid-seq-seen-colors")
    yield e
    e.close()


def test_policy_takes_one_real_step_with_an_in_workspace_action(env, policy):
    from uanb.evaluate import Decoder, greedy
    from uanb.sim.camera import in_workspace
    from uanb.sim.suction import PickPlace

    obs, _ = env.reset(seed=0)
    assert Tokenizer().unknown(obs["instruction"]) == []
    decoder = Decoder(greedy())
    action = policy.act(obs, decoder, env)
    assert isinstance(action, PickPlace)
    assert in_workspace(*action.pick[:2]) and in_workspace(*action.place[:2])
    assert -math.pi < action.place[2] <= math.pi
    assert [c.head for c in decoder.choices] == ["pick", "place"]
    assert decoder.choices[1].index[0] in range(BINS)
    env.step(action)  # the environment accepts it


def test_calibration_targets_are_the_expert_cells_inside_the_grids(env, policy):
    from uanb.sim.camera import PICK_GRID, PLACE_GRID, world_to_pixel

    obs, _ = env.reset(seed=1)
    expert = env.oracle_action()
    heads = policy.calibration_logits(obs, expert, env)
    assert set(heads) == {"pick", "place"}
    (pick, i), (place, j) = heads["pick"], heads["place"]
    assert pick.shape == PICK_GRID.shape and place.shape == PLACE_GRID.shape
    assert 0 <= i < pick.size and 0 <= j < place.size
    assert np.unravel_index(i, PICK_GRID.shape) == world_to_pixel(*expert.pick[:2])
    assert np.unravel_index(j, PLACE_GRID.shape)[1:] == world_to_pixel(*expert.place[:2])


def test_full_resolution_place_correlation_gives_the_same_grid():
    head = CLIPortHead(seed=0, place_scale=1).eval()
    with torch.no_grad():
        place = head.place_logits(obs_to_tensor(synthetic_obs(0)), TEXT, [(106, 46)])
    assert place.shape == (1, BINS, H, W) and torch.isfinite(place).all()
    with pytest.raises(ValueError, match="place_scale"):
        CLIPortHead(place_scale=4)


def test_bf16_on_a_cpu_without_native_bf16_kernels_warns_that_it_is_slow(monkeypatch):
    import warnings

    from uanb.heads import cliport as hc
    from uanb.heads import frozen

    head = hc.CLIPortHead(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", hc.SlowBF16Warning)
        monkeypatch.setattr(frozen, "native_bf16", lambda: True)
        hc.CLIPortPolicy(head, bf16=True)
        monkeypatch.setattr(frozen, "native_bf16", lambda: False)
        hc.CLIPortPolicy(head, bf16=False)  # fp32 never warns
        with pytest.raises(hc.SlowBF16Warning, match="no native bf16 kernels"):
            hc.CLIPortPolicy(head, bf16=True)
