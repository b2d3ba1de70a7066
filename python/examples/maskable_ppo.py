"""MaskablePPO (sb3-contrib) trained behind the MiniPacman shield.

`PreShield` provides `action_masks()`, which MaskablePPO uses to sample only
allowed actions, during training and evaluation. Runs only when
sb3-contrib is installed (`pip install sb3-contrib`); otherwise prints a
SKIP line and exits 0.

    python python/examples/maskable_ppo.py [--timesteps 20000]
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import shield
from shield.gym import PreShield

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from minipacman_env import MiniPacmanEnv, PacmanLabel  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[2]
MODEL = REPO / "examples/minipacman/minipacman.prism"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=20_000)
    parser.add_argument("--eval-episodes", type=int, default=20)
    args = parser.parse_args(argv)
    try:
        from sb3_contrib import MaskablePPO
        from sb3_contrib.common.maskable.utils import get_action_masks
    except ImportError:
        print("SKIP: sb3-contrib is not installed (pip install sb3-contrib); MaskablePPO example not run")
        return 0
    table = shield.compile(MODEL, "G !ghost", fallback=["stay", "left", "right", "up", "down"])
    label = PacmanLabel(shield.load_model(MODEL))
    env = PreShield(MiniPacmanEnv(table.action_names), table, label)
    model = MaskablePPO("MlpPolicy", env, seed=0, verbose=0)
    model.learn(total_timesteps=args.timesteps)
    caught, total = 0, 0.0
    for episode in range(args.eval_episodes):
        obs, info = env.reset(seed=1000 + episode)
        done = False
        while not done:
            action, _ = model.predict(obs, action_masks=get_action_masks(env))
            obs, reward, terminated, truncated, info = env.step(int(action))
            caught += int(info["caught"])
            total += reward
            done = terminated or truncated
    print(f"MaskablePPO behind the shield: {args.eval_episodes} episodes, "
          f"mean return {total / args.eval_episodes:.2f}, violations {caught}")
    return 0 if caught == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
