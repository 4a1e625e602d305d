"""The state of a PPO run at the start of a rollout, beyond the model: what a resumed run needs to
go on exactly as a run that never stopped.

An SB3 checkpoint (``model.save``) holds the policy, its optimiser and the algorithm's counters
(``num_timesteps``, the last observation, the learning-rate progress). The next steps also depend
on the training environments (their episodes in progress and random streams), the model
selection's environments (whose streams advance at every evaluation), the random generators of
torch (the policy's action samples), NumPy (the minibatch order) and Python, and the callbacks'
step counts. :func:`capture` takes all of them at the start of a rollout, when no rollout data
is half collected, and :func:`restore_envs` and :func:`restore_generators` put them back.

Only on-policy algorithms have such a clean point in their loop, and only without gSDE (whose
exploration matrices are drawn before it); an off-policy run (SAC) or a gSDE run resumes from
its model (and replay buffer) with its environments reset, and says so.
"""

from __future__ import annotations

import io
import pickle
import random
from typing import Any

import numpy as np

__all__ = ["capture", "restore_envs", "restore_generators", "write_state", "read_state", "supports_exact_resume",
           "model_bytes"]

_MONITOR_FIELDS = ("episode_returns", "episode_lengths", "episode_count", "t_start")


def supports_exact_resume(model) -> bool:
    """Whether ``model``'s loop has a rollout boundary at which :func:`capture` is complete: an
    on-policy algorithm without gSDE (SB3 draws gSDE's exploration matrices just before the
    rollout starts, and they are not in the model's zip)."""
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

    return isinstance(model, OnPolicyAlgorithm) and not getattr(model, "use_sde", False)


def _layers(venv) -> list[dict[str, Any]]:
    """The VecEnv stack, outermost first, as picklable layers: VecMonitor's counters,
    VecNormalize's statistics and running returns, and the innermost env whole."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    layers = []
    while hasattr(venv, "venv"):
        if isinstance(venv, VecNormalize):
            # its own pickling leaves out the env below and the running returns; keep the returns
            layers.append({"kind": "normalize", "state": pickle.dumps(venv), "returns": venv.returns.copy()})
        elif isinstance(venv, VecMonitor):
            layers.append({"kind": "monitor", **{k: np.copy(getattr(venv, k)) for k in _MONITOR_FIELDS}})
        else:
            raise TypeError(f"cannot capture the state of a {type(venv).__name__} wrapper")
        venv = venv.venv
    layers.append({"kind": "base", "env": pickle.dumps(venv)})
    return layers


def _rebuilt(layers: list[dict[str, Any]]):
    from stable_baselines3.common.vec_env import VecMonitor

    venv = pickle.loads(layers[-1]["env"])
    for layer in reversed(layers[:-1]):
        if layer["kind"] == "monitor":
            venv = VecMonitor(venv)
            for key in _MONITOR_FIELDS:
                setattr(venv, key, layer[key].item() if layer[key].ndim == 0 else layer[key])
        else:
            normalize = pickle.loads(layer["state"])
            normalize.set_venv(venv)
            normalize.returns = layer["returns"]
            venv = normalize
    return venv


def capture(model, eval_env) -> dict[str, Any]:
    """The state, beside the model, of a run at the start of a rollout (see the module docstring)."""
    import torch

    return {"num_timesteps": int(model.num_timesteps), "env": _layers(model.get_env()),
            "eval_env": _layers(eval_env),
            "generators": {"torch": torch.get_rng_state(), "numpy": np.random.get_state(),  # noqa: NPY002 (SB3 shuffles with it)
                           "python": random.getstate()}}


def restore_envs(state: dict[str, Any]):
    """The training and selection VecEnvs as :func:`capture` found them."""
    return _rebuilt(state["env"]), _rebuilt(state["eval_env"])


def restore_generators(state: dict[str, Any]) -> None:
    """torch's, NumPy's and Python's global generators as :func:`capture` found them (call it after
    loading the model: SB3's ``load`` seeds them again)."""
    import torch

    torch.set_rng_state(state["generators"]["torch"])
    np.random.set_state(state["generators"]["numpy"])  # noqa: NPY002
    random.setstate(state["generators"]["python"])


def write_state(path: str, state: dict[str, Any]) -> None:
    """Write ``state`` to ``path`` (a temporary file, then a rename)."""
    from baselines.atomic import written_atomically

    with written_atomically(path) as tmp, open(tmp, "wb") as f:
        pickle.dump(state, f, protocol=pickle.HIGHEST_PROTOCOL)


def read_state(path: str) -> dict[str, Any]:
    with open(path, "rb") as f:
        return pickle.load(f)


def model_bytes(model) -> bytes:
    """``model.save``'s zip, in memory."""
    buffer = io.BytesIO()
    model.save(buffer)
    return buffer.getvalue()
