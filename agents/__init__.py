"""Classical leaders behind SB3's ``predict`` protocol, and the policy-spec grammar that names them."""

from agents.loading import load_policy
from agents.open_loop import OpenLoopLeader, PhasedOpenLoopLeaders
from agents.spec import PolicySpec, parse_policy_spec

__all__ = ["OpenLoopLeader", "PhasedOpenLoopLeaders", "PolicySpec", "parse_policy_spec", "load_policy"]
