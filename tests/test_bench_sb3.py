"""The SB3 reference network computes what swarmjax's GCAPCN computes (skipped without torch)."""

import os

import jax
import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from swarmjax.bench.sb3_gcapcn import TorchGcapcn  # noqa: E402
from swarmjax.policy import GCAPCN  # noqa: E402


def test_torch_gcapcn_matches_the_flax_encoder_with_the_same_weights():
    rng = np.random.default_rng(0)
    n, features, width, moments, hops = 6, 5, 8, 2, 2
    x = rng.normal(size=(3, n, features)).astype(np.float32)
    adj = rng.uniform(size=(3, n, n)).astype(np.float32)
    mask = np.array([[1, 1, 1, 1, 0, 0], [1] * 6, [1, 0, 1, 0, 1, 0]], bool)
    flax_net = GCAPCN(width, moments, hops, layers=1)
    params = flax_net.init(jax.random.PRNGKey(0), x, adj, mask)["params"]
    torch_net = TorchGcapcn(features, width, moments, hops)
    with torch.no_grad():
        for name, layer in (("embed", torch_net.embed), ("capsule_0", torch_net.capsules[0]), ("out", torch_net.out)):
            layer.weight.copy_(torch.from_numpy(np.asarray(params[name]["kernel"]).T.copy()))
            layer.bias.copy_(torch.from_numpy(np.asarray(params[name]["bias"]).copy()))
        got = torch_net(torch.from_numpy(x), torch.from_numpy(adj), torch.from_numpy(mask.astype(np.float32))).numpy()
    want = np.asarray(flax_net.apply({"params": params}, x, adj, mask))
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5)


def test_sb3_is_timed_in_a_process_of_its_own_and_leaves_no_log_directories(tmp_path, monkeypatch):
    from swarmjax.bench.sb3_process import Sb3Process

    monkeypatch.setenv("TMPDIR", str(tmp_path))  # where SB3 puts a logger's default folder
    sb3 = Sb3Process("quick", steps=64)
    try:
        assert sb3.ready().error is None and set(sb3.notes) == {"gcapcn", "mlp"}
        assert sb3.timer("mlp")() > 0
        assert sb3.proc.pid != os.getpid()
    finally:
        sb3.close()
    assert sb3.proc.returncode == 0
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith("SB3-")] == []
