"""Drawing for ``render_mode`` ``"rgb_array"`` (headless) and ``"human"`` (a pygame window): the
scene of one lane of an engine, for the envs and the SB3 adapter alike.

Loaded lazily: pygame is only needed when rendering (``pip install "confine-env[plot]"``).
"""

from __future__ import annotations

import os
from collections import deque

import numpy as np
from gymnasium.error import DependencyNotInstalled

__all__ = ["RENDER_FPS", "Renderer", "RenderingMixin"]

RENDER_FPS = 30  # frames per second of "human" windows and of recorded videos

_BG, _PATH, _DISC, _TARGET = (250, 250, 250), (170, 170, 170), (200, 235, 200), (230, 80, 160)
_LEADER, _FOLLOWER = (40, 90, 220), (200, 40, 40)


class Renderer:
    """Draws the target path, the R disc about the target, the leader, the followers and trails."""

    def __init__(self, scenario, mode: str, fps: int, size: int = 500, trail: int = 60):
        if mode == "rgb_array":
            os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        try:
            import pygame
        except ImportError as exc:
            raise DependencyNotInstalled('pygame is needed to render: pip install "confine-env[plot]"') from exc
        self.pg = pygame
        self.mode, self.fps, self.size = mode, fps, size
        theta = np.linspace(0.0, scenario.horizon_time / scenario.T, 400)
        self.path = scenario.trajectory.position(theta)
        margin = scenario.escape_radius
        lo = self.path.min(axis=1) - margin
        hi = self.path.max(axis=1) + margin
        self.scale = size / float(np.max(hi - lo))
        self.origin = 0.5 * (lo + hi)
        self.R = scenario.physics.R
        self.trails: dict[int, list[deque]] = {}  # per lane: one trail per leader and follower
        self._last_t: dict[int, float] = {}
        self.trail_len = trail
        self.window = None
        self.clock = None
        self.surface = pygame.Surface((size, size))

    def clear(self) -> None:
        self.trails, self._last_t = {}, {}

    def _px(self, p: np.ndarray) -> tuple[int, int]:
        q = (np.asarray(p) - self.origin) * self.scale + self.size / 2
        return int(q[0]), int(self.size - q[1])

    def draw(self, engine, lane: int = 0):
        """Lane ``lane``'s frame (``rgb_array``: an (H, W, 3) uint8 array), its trails continued;
        a lane whose time went back (an autoreset) starts new trails."""
        pg = self.pg
        t = float(engine.t[lane])
        if t < self._last_t.get(lane, t):
            self.trails.pop(lane, None)
        self._last_t[lane] = t
        s = self.surface
        s.fill(_BG)
        target, _ = engine.target(engine.t[lane : lane + 1])
        target = target[:, 0]
        pg.draw.circle(s, _DISC, self._px(target), max(1, int(self.R * self.scale)))
        pg.draw.lines(s, _PATH, False, [self._px(p) for p in self.path.T], 1)
        m = engine.n_leaders
        points = [engine.leader[:, j, lane] for j in range(m)] + [engine.fol[0:2, i, lane]
                                                                 for i in range(engine.n_followers)]
        colors = [_LEADER] * m + [_FOLLOWER] * engine.n_followers
        trails = self.trails.get(lane)
        if trails is None or len(trails) != len(points):
            trails = self.trails[lane] = [deque(maxlen=self.trail_len) for _ in points]
        for trail, p, color in zip(trails, points, colors):
            trail.append(self._px(p))
            if len(trail) > 1:
                pg.draw.lines(s, tuple(int(0.5 * c + 127) for c in color), False, list(trail), 1)
        pg.draw.circle(s, _TARGET, self._px(target), 4)
        for p, color, r in zip(points, colors, [6] * m + [4] * engine.n_followers):
            pg.draw.circle(s, color, self._px(p), r)
        if self.mode == "human":
            if self.window is None:
                pg.init()
                pg.display.init()
                self.window = pg.display.set_mode((self.size, self.size))
                self.clock = pg.time.Clock()
            self.window.blit(s, (0, 0))
            pg.event.pump()
            pg.display.flip()
            self.clock.tick(self.fps)
            return None
        return np.transpose(np.array(pg.surfarray.pixels3d(s)), (1, 0, 2)).copy()

    def frames(self, engine) -> list[np.ndarray]:
        """Every lane's frame, in lane order (the vector envs' ``render``)."""
        return [self.draw(engine, lane) for lane in range(engine.num_envs)]

    def close(self) -> None:
        if self.window is not None:
            self.pg.display.quit()
            self.window = None


class RenderingMixin:
    """``render``, ``close`` and pickling for an env with ``scenario``, ``engine``, ``render_mode``
    and ``metadata["render_fps"]``: the renderer is created on first use and never pickled."""

    _renderer = None

    def render(self):
        if self.render_mode is None:
            return None
        if self._renderer is None:
            self._renderer = Renderer(self.scenario, self.render_mode, self.metadata["render_fps"])
        return self._renderer.draw(self.engine, lane=0)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None  # windows and surfaces do not pickle; they are rebuilt lazily
        return state
