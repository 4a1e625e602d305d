"""The simulation core: parameters, scenarios, the target paths, the compiled kernels (follower
dynamics, the robot model, rewards, observations), the batched engine, episodes and seeding.

Depends on numpy, numba, scipy and Gymnasium's spaces only; every env, analysis tool and benchmark
runs this one physics. Nothing here imports from :mod:`confine_env.envs`, :mod:`confine_env.wrappers`
or :mod:`confine_env.analysis`.
"""
