"""crona-train's networks and loss equal the PyTorch reference given the same weights and the
same rollout: outputs, losses and every parameter's gradient; and the training pass reproduces
the rollout's log-probabilities and values (the incremental history cache is exact)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import reference  # noqa: E402

BIN = os.environ.get("CRONA_TRAIN_BIN")


def dump(tmp, config, *extra):
    if not BIN:
        pytest.skip("set CRONA_TRAIN_BIN to the crona-train binary")
    out = tmp / config.stem
    subprocess.run([BIN, "dump-step", "--config", str(config), "--out", str(out), *extra], check=True)
    return out


def load(out):
    step = json.loads((out / "step.json").read_text())
    ro = load_file(out / "rollout.safetensors")
    weights = load_file(out / "weights.safetensors")
    grads = load_file(out / "grads.safetensors")
    net = reference.TeamNet(step["agents"], step["model"])
    missing, unexpected = net.load_state_dict(weights, strict=False)
    assert not missing and not unexpected, (missing, unexpected)
    return step, ro, net, grads


@pytest.fixture(scope="module")
def parity(tmp_path_factory):
    return load(dump(tmp_path_factory.mktemp("parity"), HERE / "configs" / "parity.toml"))


def test_rollout_has_prefix_and_episode_boundaries(parity):
    _, ro, _, _ = parity
    assert ro["a0.prefix"].shape[1] == 5
    eps = torch.cat([ro["prefix_ep"], ro["ep"]], 1)
    assert (eps[:, 1:] != eps[:, :-1]).any(), "the dumped rollout should cross an episode boundary"


def test_losses_and_gradients_equal_pytorch(parity):
    step, ro, net, grads = parity
    window = step["model"]["cache_len"]
    out = reference.losses(net, ro, step["model"], step["ppo"], window)
    for k, v in step["losses"].items():
        got = float(out[k].detach())
        assert abs(got - v) <= 1e-4 * max(1.0, abs(v)), (k, got, v)
    net.zero_grad()
    out["total"].backward()
    params = dict(net.named_parameters())
    assert set(grads) <= set(params)
    assert len(grads) > 50
    for name, g in grads.items():
        mine = params[name].grad
        assert mine is not None, name
        scale = max(g.abs().max().item(), 1e-6)
        err = (mine - g).abs().max().item()
        assert err <= 1e-3 * scale + 1e-6, (name, err, scale)


def test_training_pass_reproduces_rollout(parity):
    """At the rollout's weights the sequence pass gives the log-probs and values the incremental
    rollout computed: ratio 1 at the first epoch."""
    step, ro, net, _ = parity
    m = step["model"]
    n, t = ro["adv"].shape
    with torch.no_grad():
        zhs, bs = [], []
        for a in range(len(net.agent_net)):
            an = net.agent(a)
            g = lambda k, a=a: ro.get(f"a{a}.{k}")
            fl = lambda x: None if x is None else x.flatten(0, 1)
            tok = an.embed_obs(
                fl(g("depth")), fl(g("audio")), fl(g("instruction")), fl(g("pose")), fl(g("prev_action"))
            )
            tok = (tok + reference.step_encoding(fl(g("steps")), m["d_model"])).view(n, t, -1)
            zh = an.history(
                torch.cat([g("prefix"), tok], 1), torch.cat([ro["prefix_ep"], ro["ep"]], 1), t, m["cache_len"]
            )
            logp = an.logits(zh, g("belief")).log_softmax(-1).gather(-1, g("action").unsqueeze(-1)).squeeze(-1)
            torch.testing.assert_close(logp, g("logp"), atol=1e-4, rtol=1e-4)
            zhs.append(zh)
            bs.append(g("belief"))
        torch.testing.assert_close(net.value(zhs, bs, ro["state"]), ro["value"], atol=1e-4, rtol=1e-4)


@pytest.fixture(scope="module")
def parity_odd(tmp_path_factory):
    return load(dump(tmp_path_factory.mktemp("parity_odd"), HERE / "configs" / "parity-odd.toml"))


def test_odd_embedding_and_shared_agents_equal_reference(parity_odd):
    """Embedding size not divisible by the heads (crona-train's ceil head width, mirrored by the
    reference's own attention) and one net shared by two agents."""
    step, ro, net, grads = parity_odd
    assert [a["net"] for a in step["agents"]] == [0, 0]
    assert not net.agent(0).torch_layers
    out = reference.losses(net, ro, step["model"], step["ppo"], step["model"]["cache_len"])
    for k, v in step["losses"].items():
        got = float(out[k].detach())
        assert abs(got - v) <= 1e-4 * max(1.0, abs(v)), (k, got, v)
    net.zero_grad()
    out["total"].backward()
    params = dict(net.named_parameters())
    for name, g in grads.items():
        scale = max(g.abs().max().item(), 1e-6)
        err = (params[name].grad - g).abs().max().item()
        assert err <= 1e-3 * scale + 1e-6, (name, err, scale)
