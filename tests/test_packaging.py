"""Packaging: one version number everywhere, the licence as an SPDX expression (setuptools warns
on a table and stops accepting it in 2027), and env docstrings whose Version History has one line
per version."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

import confine_env

ROOT = Path(__file__).resolve().parents[1]
tomllib = pytest.importorskip("tomllib") if sys.version_info >= (3, 11) else pytest.importorskip("tomli")


def _project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def test_the_licence_is_an_spdx_string():
    assert _project()["license"] == "MIT"


def test_the_package_has_one_version_number():
    version = _project()["version"]
    assert confine_env.__version__ == version
    changelog = (ROOT / "CHANGELOG.md").read_text()
    assert f"## [{version}]" in changelog


@pytest.mark.parametrize("doc", ["confine_env.envs.single:ConfineEnv", "confine_env.envs.multi_leader_v1"])
def test_version_history_has_one_line_per_version(doc):
    import importlib
    import inspect

    module, _, name = doc.partition(":")
    if module.endswith("multi_leader_v1"):
        pytest.importorskip("pettingzoo")  # the multiagent extra
    obj = importlib.import_module(module)
    text = inspect.cleandoc((getattr(obj, name) if name else obj).__doc__)
    history = text.split("## Version History", 1)[1].split("\n## ", 1)[0]
    entries = [line for line in history.strip().splitlines() if line.strip()]
    assert entries and all(re.match(r"\s*\* v\d+: ", line) for line in entries), entries
