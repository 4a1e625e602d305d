#!/usr/bin/env bash
# rl-zoo3 trains PPO on confine_env/Confine-v0 from the repository's hyperparameter file, then plays the saved model.
# Run: bash rl_zoo3_train.sh [OUT]; the logs and the model go to OUT (default: a new temporary folder).
set -euo pipefail
OUT="${1:-$(mktemp -d)}"
HYPERPARAMS="$(dirname "$0")/../../../baselines/hyperparams/ppo.yml"

# 5000 steps, on 8 envs of 128 steps a rollout (the file's 64 x 256 would collect 16384 before the first update);
# the env keywords (the residual leader, 30 s episodes) are the file's
python -m rl_zoo3.train --algo ppo --env confine_env/Confine-v0 --gym-packages confine_env -conf "$HYPERPARAMS" \
    -n 5000 --hyperparams n_envs:8 n_steps:128 batch_size:256 --eval-freq -1 --seed 0 --num-threads 1 -f "$OUT" \
    --tensorboard-log "$OUT/tensorboard"

# the newest run in OUT/ppo, its env keywords read from the run's config.yml, here with 2 s episodes
python -m rl_zoo3.enjoy --algo ppo --env confine_env/Confine-v0 --gym-packages confine_env -f "$OUT" \
    --no-render -n 300 --env-kwargs horizon:2.0 --seed 0 --num-threads 1
