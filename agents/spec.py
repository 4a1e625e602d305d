"""One grammar for naming a policy, shared by ``confine evaluate``, ``confine roa`` and
:func:`agents.loading.load_policy`.

========================  ==========================================================
spec                      policy
========================  ==========================================================
``open_loop``             the paper's open-loop leader, clockwise (the direction that
                          confines in Case 1)
``open_loop:cw``          the same; ``open_loop:ccw`` counter-clockwise
``open_loop:cw:14``       clockwise at orbit frequency omega = 14 rad / time
``zero``                  a leader that stands still
``random``                uniform random actions, seed 0; ``random:SEED`` another seed
``PATH``                  a saved SB3 model (``.zip``, PPO or SAC)
``plan:BASE``             the planning leader (:mod:`agents.planning`) correcting BASE,
                          any spec above: ``plan:open_loop``, ``plan:MODEL.zip``
``plan:none``             the planning leader with no base policy (random shooting)
========================  ==========================================================

Wrapping kinds (``KIND:BASE``, the planner around another policy) take any spec as their base:
a name in :data:`WRAPPING_KINDS` makes ``KIND:open_loop:cw`` parse to
``PolicySpec(kind=KIND, base=parse_policy_spec("open_loop:cw"))``; ``KIND:none`` has no base.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace

__all__ = ["PolicySpec", "parse_policy_spec", "ACCEPTED_FORMS", "WRAPPING_KINDS", "DIRECTIONS"]

DIRECTIONS = {"cw": -1, "ccw": 1}
ACCEPTED_FORMS = ("open_loop", "open_loop:cw", "open_loop:ccw", "open_loop:cw:OMEGA", "open_loop:ccw:OMEGA",
                  "zero", "random", "random:SEED", "PATH to an SB3 model (.zip)", "plan:BASE", "plan:none")
WRAPPING_KINDS: set[str] = {"plan"}  # kinds written KIND:BASE


@dataclass(frozen=True)
class PolicySpec:
    """A parsed policy spec. ``direction`` and ``omega`` are ``None`` where the spec leaves them
    to the caller (:meth:`with_defaults`); ``text`` is the spec as written."""

    kind: str
    text: str
    direction: int | None = None  # open_loop: -1 clockwise, +1 counter-clockwise
    omega: float | None = None  # open_loop: orbit frequency; None means the scenario's
    seed: int = 0  # random
    path: str | None = None  # model
    base: PolicySpec | None = None  # wrapping kinds

    @property
    def label(self) -> str:
        """The name tables print: the spec, or a model's file name."""
        if self.kind in WRAPPING_KINDS:
            return f"{self.kind}:{'none' if self.base is None else self.base.label}"
        return os.path.basename(self.path) if self.kind == "model" else self.text

    def with_defaults(self, direction: int | None = None, omega: float | None = None) -> PolicySpec:
        """Fill what the spec left open (command-line flags such as ``--direction``)."""
        if self.base is not None:
            return replace(self, base=self.base.with_defaults(direction, omega))
        if self.kind != "open_loop":
            return self
        return replace(self, direction=self.direction if self.direction is not None else direction,
                       omega=self.omega if self.omega is not None else omega)


def _error(text: str, why: str) -> ValueError:
    return ValueError(f"policy spec {text!r}: {why}; accepted forms: {', '.join(ACCEPTED_FORMS)}")


def _open_loop(text: str, args: list[str]) -> PolicySpec:
    if len(args) > 2:
        raise _error(text, "open_loop takes at most a direction and an omega")
    direction = None
    if args:
        if args[0] not in DIRECTIONS:
            raise _error(text, f"the direction must be cw or ccw, got {args[0]!r}")
        direction = DIRECTIONS[args[0]]
    omega = None
    if len(args) == 2:
        try:
            omega = float(args[1])
        except ValueError:
            raise _error(text, f"omega must be a number, got {args[1]!r}") from None
        if not (math.isfinite(omega) and omega >= 0):
            raise _error(text, f"omega must be a finite number >= 0, got {args[1]!r}")
    return PolicySpec("open_loop", text, direction=direction, omega=omega)


def _random(text: str, args: list[str]) -> PolicySpec:
    if len(args) > 1:
        raise _error(text, "random takes at most a seed")
    if not args:
        return PolicySpec("random", text)
    if not args[0].isdigit():
        raise _error(text, f"the seed must be an integer >= 0, got {args[0]!r}")
    return PolicySpec("random", text, seed=int(args[0]))


def _zero(text: str, args: list[str]) -> PolicySpec:
    if args:
        raise _error(text, "zero takes no arguments")
    return PolicySpec("zero", text)


_KINDS = {"open_loop": _open_loop, "zero": _zero, "random": _random}


def parse_policy_spec(text: str | PolicySpec) -> PolicySpec:
    """Parse a policy spec (see the module docstring).

    Raises:
        ValueError: naming the spec and listing the accepted forms.
    """
    if isinstance(text, PolicySpec):
        return text
    if not isinstance(text, str) or not text:
        raise _error(str(text), "expected a non-empty string")
    head, _, rest = text.partition(":")
    if head in WRAPPING_KINDS:
        if not rest:
            raise _error(text, f"{head} wraps another policy: {head}:BASE")
        return PolicySpec(head, text, base=None if rest == "none" else parse_policy_spec(rest))
    if head in _KINDS:
        return _KINDS[head](text, rest.split(":") if rest else [])
    # keywords first, so that a file named "zero" does not shadow the keyword
    if os.path.exists(text) or os.path.exists(text + ".zip"):
        return PolicySpec("model", text, path=text)
    if text.endswith(".zip"):
        raise _error(text, "no such model file")
    raise _error(text, "unknown policy")
