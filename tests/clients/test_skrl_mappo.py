"""skrl (the released 2.x) trains MAPPO on the PettingZoo env ``multi_leader_v1`` with two leaders, a
policy per leader on its observation and a critic on the global state: docs/examples/clients/skrl_mappo.py."""

from __future__ import annotations

import runpy
import warnings
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "clients" / "skrl_mappo.py"
pytest.importorskip("skrl")
pytest.importorskip("pettingzoo")


def test_mappo_trains_each_leader_with_a_critic_on_the_state(tmp_path):
    import torch

    from confine_env import multi_leader_v1

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        checkpoint = runpy.run_path(str(EXAMPLE))["main"](tmp_path)
    assert [str(w.message) for w in caught] == []
    assert checkpoint == tmp_path / "mappo" / "checkpoints" / "agent_1024.pt"  # written at the last step
    env = multi_leader_v1.parallel_env(n_leaders=2)
    state = torch.load(checkpoint, weights_only=False)
    assert sorted(state) == env.possible_agents
    for agent in env.possible_agents:
        # 4 rollouts, each 4 epochs of 4 mini-batches: 64 Adam steps on every parameter
        assert {int(p["step"]) for p in state[agent]["optimizer"]["state"].values()} == {64}
        assert state[agent]["policy"]["net.0.weight"].shape[1] == env.observation_space(agent).shape[0]
        assert state[agent]["value"]["net.0.weight"].shape[1] == env.state_space.shape[0]
