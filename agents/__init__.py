"""Classical leaders behind SB3's ``predict`` protocol."""

from agents.open_loop import OpenLoopLeader

__all__ = ["OpenLoopLeader"]
