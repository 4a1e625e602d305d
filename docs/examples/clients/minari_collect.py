"""Minari: record three episodes of the paper's open-loop leader on confine_env/Confine-v0 as a dataset,
then load it back.

Run: ``python minari_collect.py``; the dataset goes to ``$MINARI_DATASETS_PATH`` (default here: a new
temporary folder, not Minari's ``~/.minari/datasets``).
"""

from __future__ import annotations

import os
import tempfile

import gymnasium as gym
import minari

import confine_env  # noqa: F401  (registers confine_env/Confine-v0)
from agents import OpenLoopLeader

DATASET_ID = "confine/case1-open-loop-cw-v0"
# Minari warns for each of these that a dataset lacks: say what the data is and where it comes from
ABOUT = {
    "algorithm_name": "OpenLoopLeader(direction=-1): the paper's clockwise open-loop leader",
    "author": "confine-env developers",
    "author_email": "the confine-env issue tracker",
    "code_permalink": "docs/examples/clients/minari_collect.py (confine-env)",
    "description": "Case 1 of confine_env/Confine-v0 with horizon=0.5 (25 steps), env seeds 0, 1, 2.",
}


def main(episodes: int = 3) -> minari.MinariDataset:
    """Collect ``episodes`` episodes, create the dataset and return it as loaded from disk."""
    os.environ.setdefault("MINARI_DATASETS_PATH", tempfile.mkdtemp(prefix="minari_"))
    env = minari.DataCollector(gym.make("confine_env/Confine-v0", horizon=0.5))
    leader = OpenLoopLeader.from_env(env, direction=-1)
    for seed in range(episodes):
        env.reset(seed=seed)
        for k in range(env.spec.max_episode_steps):
            # float64 actions, in the float64 action space (in float32 they would cut into the keep-out circle)
            _, _, terminated, truncated, _ = env.step(leader.action(k))
            if terminated or truncated:
                break
    env.create_dataset(DATASET_ID, eval_env=env.spec, **ABOUT)
    env.close()
    return minari.load_dataset(DATASET_ID)


if __name__ == "__main__":
    dataset = main()
    print(dataset.spec.dataset_id, dataset.total_episodes, "episodes,", dataset.total_steps, "steps, in",
          os.environ["MINARI_DATASETS_PATH"])
