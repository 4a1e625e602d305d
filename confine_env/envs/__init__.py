"""The environments over the core's engine: :mod:`~confine_env.envs.single` (``Confine-v0``),
:mod:`~confine_env.envs.vector` (its native vector form) and the PettingZoo env of several leaders,
whose versioned face is :mod:`~confine_env.envs.multi_leader_v1` (it needs PettingZoo; nothing here
imports it until asked)."""
