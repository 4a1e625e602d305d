"""tianshou's high-level API (the released 2.x) trains PPO on Confine-v0 from its registered id:
docs/examples/clients/tianshou_ppo.py."""

from __future__ import annotations

import runpy
import warnings
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "clients" / "tianshou_ppo.py"
pytest.importorskip("tianshou")


def test_ppo_collects_its_steps_updates_tests_and_saves_the_policy(tmp_path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        stats = runpy.run_path(str(EXAMPLE))["main"](tmp_path)
    # tianshou 2.1.0 leaves its log.txt open (a ResourceWarning, which Python shows only when asked to);
    # anything else is a failure
    assert [str(w.message) for w in caught if w.category is not ResourceWarning] == []
    assert stats.train_step == 2 * 1024  # two epochs of 1024 environment steps
    assert stats.update_step == 4  # one update per 512 collected steps
    assert stats.train_episode > 0 and stats.test_episode >= 2  # 100-step episodes ended and were tested
    assert (tmp_path / "ppo" / "exp_seed=0" / "policy.pt").is_file()
