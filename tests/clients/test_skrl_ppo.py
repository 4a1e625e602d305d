"""skrl (the released 2.x) trains PPO on Confine-v0, through ``wrap_env`` on one env and on the native
vector env, with the trainer's defaults (``headless=False``): docs/examples/clients/skrl_ppo.py."""

from __future__ import annotations

import runpy
import warnings
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "clients" / "skrl_ppo.py"
pytest.importorskip("skrl")


def test_ppo_runs_its_steps_and_updates_on_the_single_and_the_vector_env(tmp_path):
    import torch

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        checkpoints = runpy.run_path(str(EXAMPLE))["main"](tmp_path)
    assert [str(w.message) for w in caught] == []
    # the trainer writes its one checkpoint at the last requested step (1024 single, 256 on each of 8 lanes)
    assert checkpoints == {"single": tmp_path / "single" / "checkpoints" / "agent_1024.pt",
                           "vector": tmp_path / "vector" / "checkpoints" / "agent_256.pt"}
    for path in checkpoints.values():
        state = torch.load(path, weights_only=False)
        # 4 rollouts, each 4 epochs of 4 mini-batches: 64 Adam steps on every parameter
        assert {int(p["step"]) for p in state["optimizer"]["state"].values()} == {64}
        assert state["policy"]["net.0.weight"].shape == (64, 18)  # Case 1's observation
