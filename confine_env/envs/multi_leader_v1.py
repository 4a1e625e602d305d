"""Several leaders confine the followers together: a PettingZoo environment.

| | |
|---|---|
| Agents | ``leader_0 .. leader_{M-1}`` (``n_leaders``, default 2) |
| Action Shape | ``(2,)`` per agent: its velocity / ``leader_max_speed``, ``Box(-1, 1)`` |
| Observation Shape | ``(6 + 4 (M - 1) + 4 N,)`` per agent |
| State Shape | ``(4 M + 2 + 4 N,)`` |
| Creation | ``from confine_env import multi_leader_v1; env = multi_leader_v1.parallel_env()`` |

Every follower feels the sum of all leaders' repulsions (eq:MainSys with one term per leader),
integrated by the same kernel as the single-leader env. The confinement reward of
:mod:`confine_env.core.rewards` is shared by all agents; each agent's own keep-out cost (it came
within R of the target during the step) is ``infos[agent]["cost"]``. All agents end together:
terminated when a follower escapes (or the integrator fails), truncated at the horizon or after
``max_cycles`` steps.

## Observation (agent j, float32, all relative to the target, clipped to the space's bounds)
The single env's layout seen from leader j, with the other leaders inserted before the
followers: own position / R (2), target velocity / leader_max_speed (2), own last velocity /
leader_max_speed (2), then the other leaders in the order j+1, j+2, ... (mod M), each position
/ R and velocity / leader_max_speed (4 each), then every follower's position / R and velocity /
velocity_scale (4 each). The table with the bounds is in :mod:`confine_env.core.observations`. The
cyclic order makes the observation the same function for every agent, so one shared policy
serves them all; with M = 1 it is exactly the single env's observation.

## State
All leaders in label order (position / R, velocity / leader_max_speed), the target velocity,
and the followers.

## Info
Each agent's info has the single env's keys and dtypes on every step and after every reset
(``termination_reason`` an integer code), with ``"cost"`` that agent's own keep-out cost and
``"leader"`` / ``"leader_velocity"`` every leader's ``(M, 2)``.

## Starting State
As the single env; leader j starts on the orbit at phase ``leader_start_phase + 2 pi j / M``.
``reset(options=...)`` takes ``"followers"`` (N, 4), ``"leader"`` (M, 2) and ``"init_radius"``;
other keys are ignored.

## Arguments
``parallel_env(n_leaders=2, scenario="case1", render_mode=None, max_cycles=None, **overrides)``;
``overrides`` as for ``confine_env/Confine-v0``; ``residual=+1|-1`` makes each agent's action a
correction to its phased open-loop leader; ``keepout_filter=m`` filters each leader's velocity so
that it keeps ``(1 + m) R`` from the target, or does not come closer inside that band
(:mod:`confine_env.core.keepout_filter`). The unicycle follower is single-leader only.

## Version History
* v1: the single env's observation order, entries clipped to their declared bounds, and fixed info keys.
* v0: initial release.
"""

from __future__ import annotations

from confine_env.envs.multi_leader import ENV_ID, MultiLeaderEnv, env, parallel_env, raw_env

__all__ = ["env", "parallel_env", "raw_env", "MultiLeaderEnv"]

def _register() -> None:
    try:
        from pettingzoo import register
    except ImportError:  # older PettingZoo: no registry
        return
    from pettingzoo import aec_registry, parallel_registry

    if ENV_ID not in parallel_registry:
        register("parallel", ENV_ID, entry_point="confine_env.envs.multi_leader_v1:parallel_env")
    if ENV_ID not in aec_registry:
        register("aec", ENV_ID, entry_point="confine_env.envs.multi_leader_v1:raw_env")


_register()
