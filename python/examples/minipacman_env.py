"""A Gymnasium MiniPacman that matches `examples/minipacman/minipacman.prism`.

Pacman and a ghost on an N x N grid (N odd, default 5) whose cells with
both coordinates even are pillars. Each step Pacman moves (left, right,
down, up, stay; into a pillar or off the grid: stays) and, in the same
step, the ghost moves from its old cell in one of the four directions or
stays, each with probability 1/5 (also blocked). Pacman is caught when both
end the step in the same cell (the model's label `ghost`). A food pellet
sits on a free cell; eating it gives +1 and a new pellet appears. Being
caught gives -10 and ends the episode.

Observation: `[px, py, gx, gy, fx, fy]` (1-based cells). Action `i` is the
move named `action_names[i]`; pass a table's `action_names` so that env
actions are table actions. `PacmanLabel(model)` maps an observation to the
values of the model's variables `(px, py, gx, gy)`, which the shield
observes through its table's state encoder.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

MOVES = {"left": (-1, 0), "right": (1, 0), "down": (0, -1), "up": (0, 1), "stay": (0, 0)}
GHOST_MOVES = [(-1, 0), (1, 0), (0, -1), (0, 1), (0, 0)]


class MiniPacmanEnv(gym.Env):
    """MiniPacman on an N x N grid with pillars (see the module doc)."""

    metadata = {"render_modes": ["ansi"]}

    def __init__(self, action_names=("left", "right", "down", "up", "stay"), n: int = 5,
                 max_steps: int = 200, render_mode=None):
        self.n = n
        self.action_names = list(action_names)
        self._moves = [MOVES[a] for a in self.action_names]
        self.max_steps = max_steps
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Box(0, n, shape=(6,), dtype=np.int64)
        self.action_space = gym.spaces.Discrete(len(self.action_names))
        self.free = [(x, y) for x in range(1, n + 1) for y in range(1, n + 1) if not self._wall(x, y)]

    def _wall(self, x: int, y: int) -> bool:
        return not (1 <= x <= self.n and 1 <= y <= self.n) or (x % 2 == 0 and y % 2 == 0)

    def _move(self, cell, d):
        x, y = cell[0] + d[0], cell[1] + d[1]
        return cell if self._wall(x, y) else (x, y)

    def _obs(self):
        return np.array([*self.pacman, *self.ghost, *self.food], dtype=np.int64)

    def _new_food(self):
        options = [c for c in self.free if c != self.pacman and c != self.ghost]
        return options[self.np_random.integers(len(options))]

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pacman, self.ghost = (1, 1), (self.n, self.n)
        self.food = self._new_food()
        self.steps = 0
        return self._obs(), {}

    def step(self, action):
        self.pacman = self._move(self.pacman, self._moves[int(action)])
        self.ghost = self._move(self.ghost, GHOST_MOVES[self.np_random.integers(5)])
        self.steps += 1
        caught = self.pacman == self.ghost
        reward = -10.0 if caught else 0.0
        if not caught and self.pacman == self.food:
            reward += 1.0
            self.food = self._new_food()
        truncated = self.steps >= self.max_steps
        return self._obs(), reward, caught, truncated, {"caught": caught}

    def render(self):
        rows = []
        for y in range(self.n, 0, -1):
            row = ""
            for x in range(1, self.n + 1):
                c = (x, y)
                row += ("G" if c == self.ghost else "P" if c == self.pacman
                        else "#" if self._wall(x, y) else "." if c == self.food else " ")
            rows.append(row)
        return "\n".join(rows)


class PacmanLabel:
    """Observation -> the values of the model's variables in the order the
    table's encoder reads them (the model's declaration order, a subset of
    `(px, py, gx, gy)`); picklable, for vector envs."""

    def __init__(self, model):
        self.order = [("px", "py", "gx", "gy").index(v) for v in model.variables]

    def __call__(self, obs) -> list:
        return [int(obs[i]) for i in self.order]
