"""policy_kwargs from YAML, read without eval (baselines/policy_kwargs.py)."""

from __future__ import annotations

import pytest

from baselines.policy_kwargs import parse_policy_kwargs


def test_rl_zoo3_strings_parse_to_the_same_dicts_as_eval():
    assert parse_policy_kwargs("dict(net_arch=[64, 64], log_std_init=-1.5)") == {"net_arch": [64, 64],
                                                                                 "log_std_init": -1.5}
    assert parse_policy_kwargs("dict(net_arch=dict(pi=[64], vf=[32, 32]), ortho_init=False, x=None, y=(1, +2))") == \
        {"net_arch": {"pi": [64], "vf": [32, 32]}, "ortho_init": False, "x": None, "y": (1, 2)}
    assert parse_policy_kwargs("{'net_arch': [8], 'squash_output': True}") == {"net_arch": [8], "squash_output": True}
    assert parse_policy_kwargs(None) is None


def test_activation_names_become_torch_modules():
    nn = pytest.importorskip("torch").nn
    assert parse_policy_kwargs("dict(activation_fn=nn.ReLU)") == {"activation_fn": nn.ReLU}
    assert parse_policy_kwargs("dict(activation_fn=th.nn.Tanh)") == {"activation_fn": nn.Tanh}
    assert parse_policy_kwargs({"net_arch": [64], "activation_fn": "nn.Tanh"}) == {"net_arch": [64],
                                                                                 "activation_fn": nn.Tanh}
    with pytest.raises(ValueError, match="no module 'Relu'"):
        parse_policy_kwargs("dict(activation_fn=nn.Relu)")
    with pytest.raises(ValueError, match="no module 'init'"):
        parse_policy_kwargs("dict(activation_fn=nn.init)")  # a submodule, not a class


@pytest.mark.parametrize("source, why", [
    ("__import__('os').system('true')", "not a literal"),
    ("dict(net_arch=[64] * 2)", "not a literal"),
    ("dict(x=os.system)", "not a torch module name"),
    ("dict(**other)", r"dict\(\*\*...\)"),
    ("[64, 64]", "expected dict"),
    ("dict(net_arch=[64", "not a Python expression"),
    ("dict(x=-'a')", "not a literal"),
])
def test_anything_but_literals_is_refused(source, why):
    with pytest.raises(ValueError, match=why):
        parse_policy_kwargs(source)


def test_the_hyperparameter_files_parse():
    pytest.importorskip("yaml")
    from baselines.train import load_hyperparams

    assert parse_policy_kwargs(load_hyperparams("ppo")["policy_kwargs"]) == {"net_arch": [64, 64], "log_std_init": -1.5}
    assert parse_policy_kwargs(load_hyperparams("sac")["policy_kwargs"]) == {"net_arch": [128, 128]}


def test_hyperparameter_files_share_one_env_kwargs_anchor():
    """The YAML anchor resolves to the training env options that the shipped model's config records."""
    yaml = pytest.importorskip("yaml")
    from baselines.train import HYPERPARAMS, load_hyperparams

    with open(f"{HYPERPARAMS}/../models/ppo_case1.config.yml") as f:
        shipped = yaml.safe_load(f)["hyperparams"]
    assert load_hyperparams("ppo") == shipped  # `confine train --seed 0` writes the same config
    assert load_hyperparams("sac")["env_kwargs"] == shipped["env_kwargs"]
    for algo in ("ppo", "sac"):
        with open(f"{HYPERPARAMS}/{algo}.yml") as f:
            assert "env_kwargs: *training-env" in f.read()
