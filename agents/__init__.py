"""Leaders behind SB3's ``predict`` protocol (the paper's open loop, the planner), and the
policy-spec grammar that names them."""

from agents.loading import load_policy
from agents.open_loop import OpenLoopLeader, PhasedOpenLoopLeaders
from agents.planning import PlannerOptions, PlanningLeader
from agents.spec import PolicySpec, parse_policy_spec

__all__ = ["OpenLoopLeader", "PhasedOpenLoopLeaders", "PlanningLeader", "PlannerOptions", "PolicySpec",
           "parse_policy_spec", "load_policy"]
