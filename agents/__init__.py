"""Classical leaders behind SB3's ``predict`` protocol."""

from agents.open_loop import OpenLoopLeader, PhasedOpenLoopLeaders

__all__ = ["OpenLoopLeader", "PhasedOpenLoopLeaders"]
