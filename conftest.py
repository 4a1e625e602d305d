"""Test collection: skip modules and test files whose optional extra is not installed."""

import importlib.util

collect_ignore = []
if importlib.util.find_spec("stable_baselines3") is None:  # the "train" extra
    collect_ignore += ["confine_env/sb3_vec_env.py", "tests/test_sb3_adapter.py", "tests/test_training.py",
                       "tests/test_warm_start.py", "baselines/warm_start.py", "tests/test_egocentric.py"]
if importlib.util.find_spec("pettingzoo") is None:  # the "multiagent" extra
    collect_ignore += ["confine_env/multi_leader_v1.py"]
