"""Test collection: skip the test files whose optional extra is not installed.

Library modules need no entry here: a module at the edge that imports an optional framework
(``confine_env.wrappers.sb3``, the PettingZoo env) is skipped by the doctest collection when its
framework is missing (``--doctest-ignore-import-errors``), and ``tests/test_layering.py`` imports
every module, so an import error of any other kind still fails.
"""

import importlib.util

collect_ignore = []
if importlib.util.find_spec("stable_baselines3") is None:  # the "train" extra
    collect_ignore += ["tests/wrappers/test_sb3.py", "tests/baselines/test_training.py",
                       "tests/baselines/test_warm_start.py", "tests/agents/test_egocentric.py"]
