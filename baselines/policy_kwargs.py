"""``policy_kwargs`` from a hyperparameter file, read without ``eval``.

rl-zoo3 stores them as Python source (``"dict(net_arch=[64, 64], log_std_init=-1.5)"``) and
evaluates it; here the source is parsed with :mod:`ast` and only literals are accepted:
``dict(...)`` and ``{...}``, lists, tuples, numbers, strings, booleans, ``None``, and the names of
torch modules such as ``nn.ReLU`` or ``th.nn.Tanh`` (activation functions), and the project's
features extractors by name (``features_extractor_class=FollowerSetExtractor``). A mapping in the
YAML works too; string values naming a torch module (``activation_fn: nn.ReLU``) or an extractor
(``features_extractor_class: FollowerSetExtractor``) become the class.
"""

from __future__ import annotations

import ast
from collections.abc import Mapping
from typing import Any

__all__ = ["parse_policy_kwargs"]

_TORCH_PREFIXES = ("nn", "th.nn", "torch.nn")
_MODULE_KEYS = ("activation_fn",)  # mapping values that name a torch module
_EXTRACTOR_KEY = "features_extractor_class"
_EXTRACTORS = {"FollowerSetExtractor": "agents.set_features"}  # name -> module


def _extractor(name: str, source: str):
    if name not in _EXTRACTORS:
        raise ValueError(f"policy_kwargs {source!r}: unknown features extractor {name!r}; known: {sorted(_EXTRACTORS)}")
    import importlib

    return getattr(importlib.import_module(_EXTRACTORS[name]), name)


def _torch_module(dotted: str, source: str):
    prefix, _, name = dotted.rpartition(".")
    if prefix not in _TORCH_PREFIXES:
        raise ValueError(f"policy_kwargs {source!r}: {dotted!r} is not a torch module name (nn.NAME)")
    import torch

    cls = getattr(torch.nn, name, None)
    if not (isinstance(cls, type) and issubclass(cls, torch.nn.Module)):
        raise ValueError(f"policy_kwargs {source!r}: torch.nn has no module {name!r}")
    return cls


def _dotted(node: ast.AST) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        head = _dotted(node.value)
        return None if head is None else f"{head}.{node.attr}"
    return None


def _value(node: ast.AST, source: str) -> Any:
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        inner = _value(node.operand, source)
        if isinstance(inner, (int, float)) and not isinstance(inner, bool):
            return -inner if isinstance(node.op, ast.USub) else inner
    if isinstance(node, ast.List):
        return [_value(e, source) for e in node.elts]
    if isinstance(node, ast.Tuple):
        return tuple(_value(e, source) for e in node.elts)
    if isinstance(node, ast.Dict) and None not in node.keys:
        return {_value(k, source): _value(v, source) for k, v in zip(node.keys, node.values)}
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
        if any(kw.arg is None for kw in node.keywords):
            raise ValueError(f"policy_kwargs {source!r}: dict(**...) is not accepted")
        return {kw.arg: _value(kw.value, source) for kw in node.keywords}
    dotted = _dotted(node)
    if dotted in _EXTRACTORS:
        return _extractor(dotted, source)
    if dotted is not None and "." in dotted:
        return _torch_module(dotted, source)
    raise ValueError(f"policy_kwargs {source!r}: {ast.unparse(node)!r} is not a literal, dict(...) or nn.NAME")


def parse_policy_kwargs(value: str | Mapping | None) -> dict | None:
    """``policy_kwargs`` as SB3 takes them, from a hyperparameter file's value (see the module
    docstring); ``None`` stays ``None``.

    Raises:
        ValueError: anything but the accepted literals, naming the offending part.
    """
    if value is None:
        return None
    if isinstance(value, Mapping):
        def resolved(key, v):
            if isinstance(v, str) and key in _MODULE_KEYS:
                return _torch_module(v, str(dict(value)))
            return _extractor(v, str(dict(value))) if isinstance(v, str) and key == _EXTRACTOR_KEY else v

        return {k: resolved(k, v) for k, v in value.items()}
    if not isinstance(value, str):
        raise ValueError(f"policy_kwargs must be a mapping or a dict(...) string, got {value!r}")
    try:
        tree = ast.parse(value.strip(), mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"policy_kwargs {value!r}: not a Python expression ({exc.msg})") from None
    parsed = _value(tree.body, value)
    if not isinstance(parsed, dict):
        raise ValueError(f"policy_kwargs {value!r}: expected dict(...) or {{...}}, got {type(parsed).__name__}")
    return parsed
