"""Adapters of the batched engine to other frameworks' vector APIs, one module per framework, each
importing its framework only inside itself: :mod:`~confine_env.wrappers.sb3` (stable-baselines3)."""
