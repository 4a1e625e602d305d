"""The success-threshold curriculum (confine_env.core.curriculum) and its batched env: a level
advances only when enough of its episodes ended confined, and model selection plays the full task."""

from __future__ import annotations

import numpy as np
import pytest

from confine_env.core.curriculum import Curriculum, CurriculumProgress
from confine_env.wrappers.sb3 import RandomizedSB3VecEnv, make_sb3_vec_env

STILL = {"target_speed": [0.0, 0.0], "n_followers": [3, 3], "A_scale": [1.0, 1.0], "k_scale": [1.0, 1.0],
         "alpha": [10.0, 10.0], "init_radius": [0.02, 0.02]}  # a target at rest, followers near it
MOVING = {**STILL, "target_speed": [1.0, 1.0], "families": ["circle"], "circle_radius": [2.0, 2.0]}


def test_a_level_advances_on_enough_confined_episodes_and_the_last_one_stays():
    progress = CurriculumProgress(Curriculum(levels=(STILL, MOVING), threshold=0.75, min_episodes=10))
    progress.record(8, 8)
    assert not progress.advance() and progress.level == 0  # too few episodes, all confined
    progress.record(4, 0)
    assert not progress.advance() and progress.level == 0  # 8 of 12 < 0.75
    progress.record(12, 12)
    assert progress.advance() and progress.level == 1 and progress.history == [(0, 24, 20)]
    assert (progress.episodes, progress.confined) == (0, 0)  # the new level counts afresh
    assert progress.randomization.target_speed == (1.0, 1.0)
    progress.record(100, 100)
    assert not progress.advance() and progress.level == 1  # the last level stays


def test_the_rule_reads_the_recent_episodes_not_the_levels_history():
    progress = CurriculumProgress(Curriculum(levels=(STILL, MOVING), threshold=0.8, min_episodes=10))
    progress.record(100, 0)  # a long failing start at the level
    assert not progress.advance()
    progress.record(9, 9)  # 9 of the last 10 confined, 9 of 109 in all
    assert progress.advance() and progress.level == 1 and progress.history == [(0, 109, 9)]


@pytest.mark.parametrize(("options", "name"), [({"levels": []}, "levels"), ({"levels": [STILL], "threshold": 1.5},
                                                                                 "threshold"),
                                                ({"levels": [STILL], "min_episodes": 0}, "min_episodes"),
                                                ({"levels": [STILL], "speed": 1}, "speed")])
def test_a_bad_curriculum_is_refused_naming_what_is_wrong(options, name):
    with pytest.raises(ValueError, match=name):
        Curriculum.from_options(options)


def _play(curriculum: dict, steps: int) -> RandomizedSB3VecEnv:
    env = make_sb3_vec_env(4, curriculum=curriculum, randomization_groups=2, redraw_every=20, horizon=0.2)
    env.seed(0)
    env.reset()
    for _ in range(steps):
        env.step_async(np.zeros((4, 2)))
        env.step_wait()
    return env


def test_the_batched_env_moves_to_the_next_level_once_the_learner_confines():
    # a leader at rest on its orbit's circle and followers at a target at rest: every 10-step episode
    # ends confined, so the first redraw after 8 episodes starts the moving level
    env = _play({"levels": [STILL, MOVING], "threshold": 0.9, "min_episodes": 8}, 45)
    assert isinstance(env, RandomizedSB3VecEnv) and env.progress.level == 1
    assert env.randomization.target_speed == (1.0, 1.0)
    assert env.progress.history[0][1] >= 8 and env.progress.history[0][2] == env.progress.history[0][1]
    # the same level that cannot be passed (followers start beyond R): it stays
    unpassable = {**STILL, "init_radius": [5.0, 5.0]}
    env = _play({"levels": [unpassable, MOVING], "threshold": 0.1, "min_episodes": 8}, 45)
    assert env.progress.level == 0 and env.progress.episodes >= 8 and env.progress.confined == 0


def test_model_selection_plays_the_full_task_in_the_curriculums_encoding():
    from baselines.train import selection_env_kwargs

    train_kw = {"curriculum": {"levels": [STILL, {**MOVING, "n_followers": [1, 5]}]}, "horizon": 2.0,
                "redraw_every": 500, "randomization_groups": 4, "tracking_penalty": 0.5}
    assert selection_env_kwargs(train_kw) == {"observation_encoding": "set", "max_followers": 5,
                                              "tracking_penalty": 0.5}
    env = make_sb3_vec_env(2, **selection_env_kwargs(train_kw))
    assert env.scenario.n_followers == 3 and env.scenario.T == pytest.approx(40 * np.pi)  # Case 1 itself
    assert env.observation_space.shape == make_sb3_vec_env(2, curriculum=train_kw["curriculum"]).observation_space.shape
