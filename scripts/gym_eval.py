#!/usr/bin/env python3
"""Runs a walker-trained actor (safetensors, the study's module names) in Gymnasium's own
BipedalWalker-v3 on the courses `walker eval` uses (the env reset with the seed once, then
reset()), deterministically, and prints `walker eval`'s summary (plus the falls and the
Gymnasium version). Hardcore courses (`BipedalWalkerHardcore-v3`, 2000 steps) only with
--hardcore: unlike `walker eval --checkpoint`, an actor file does not say where it trained.

A development tool like the fixture scripts (Gymnasium, Box2D 2.3 and PyTorch are not
needed to build or test walker):

    pip install torch safetensors gymnasium==1.4.0 box2d==2.3.10
    python3 scripts/gym_eval.py --algo td3 \\
        --actor scripts/results/compare-thesis/td3-seed0/actor.safetensors --episodes 100
"""
import argparse
import json
import os
import sys

import gymnasium as gym
import numpy as np
import torch
from safetensors.torch import load_file

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from torch_fixtures import DdpgActor, Td3Actor  # noqa: E402

SOLVED_MEAN = 300.0


def actor_from(algo, path):
    state = load_file(path)
    if algo == "td3":
        actor = Td3Actor(state["fc1.weight"].shape[1], state["mu.weight"].shape[0],
                         fc1=state["fc1.weight"].shape[0], fc2=state["fc2.weight"].shape[0])
    else:
        actor = DdpgActor(state["fc1.weight"].shape[1], state["fc3.weight"].shape[0],
                          fc_units=state["fc1.weight"].shape[0], fc1_units=state["fc2.weight"].shape[0])
    actor.load_state_dict(state)
    # Batch-norm from its running statistics, as `walker eval` acts.
    return actor.eval()


def returns(actor, hardcore, seed, episodes):
    env = gym.make("BipedalWalkerHardcore-v3" if hardcore else "BipedalWalker-v3")
    out, falls = [], 0
    for k in range(episodes):
        obs, _ = env.reset(seed=seed if k == 0 else None)
        total, done = 0.0, False
        while not done:
            with torch.no_grad():
                action = actor(torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0))[0]
            obs, reward, terminated, truncated, _ = env.step(action.numpy().astype(np.float64))
            total += reward
            done = terminated or truncated
            falls += int(terminated and reward == -100)
        out.append(total)
    env.close()
    return out, falls


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algo", choices=["td3", "ddpg"], required=True)
    p.add_argument("--actor", required=True, help="actor.safetensors")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=1000, help="walker eval's default test seed")
    p.add_argument("--hardcore", action="store_true")
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    if a.episodes < 1:
        p.error(f"--episodes {a.episodes}: must be at least 1")
    if not 0 <= a.seed < 2**64:
        p.error(f"--seed {a.seed}: must be an unsigned 64-bit integer")
    torch.set_num_threads(1)
    rets, falls = returns(actor_from(a.algo, a.actor), a.hardcore, a.seed, a.episodes)
    r = np.array(rets)
    summary = {"mean": float(r.mean()), "std": float(r.std()), "min": float(r.min()),
               "max": float(r.max()), "episodes": a.episodes, "solved": bool(r.mean() >= SOLVED_MEAN),
               "falls": falls, "env": f"gymnasium {gym.__version__}"}
    if a.json:
        print(json.dumps(summary))
    else:
        print(f"{a.algo} over {a.episodes} episodes (seed {a.seed}, {'hardcore' if a.hardcore else 'normal'}, "
              f"Gymnasium {gym.__version__}): mean {summary['mean']:.1f} +- {summary['std']:.1f}, "
              f"min {summary['min']:.1f}, max {summary['max']:.1f}, {falls} falls: "
              + ("solved (mean >= 300)" if summary["solved"] else "not solved (mean < 300)"))


if __name__ == "__main__":
    main()
