#!/usr/bin/env python3
"""Runs a walker-trained actor (safetensors, the study's module names, or CleanRL's SAC
`Actor`'s) in Gymnasium's own BipedalWalker-v3 on the courses `walker eval` uses (the env reset with the seed once, then
reset()), deterministically, and prints `walker eval`'s summary (plus the falls and the
Gymnasium version). Hardcore courses (`BipedalWalkerHardcore-v3`, 2000 steps) only with
--hardcore: unlike `walker eval --checkpoint`, an actor file does not say where it trained.

A development tool like the fixture scripts (Gymnasium, Box2D 2.3 and PyTorch are not
needed to build or test walker):

    pip install -r scripts/requirements.txt   # torch, safetensors, gymnasium 1.4.0, box2d 2.3.10, pygame
    python3 scripts/gym_eval.py --algo td3 \\
        --actor scripts/results/compare-thesis/td3-seed0/actor.safetensors --episodes 100

With --folder DIR (a comparison or its published copy) it tests every actor of every run of
--algo in DIR (the final `actor.safetensors` and the `best-actor.safetensors` where kept) on
the courses of each run's own solved test (its solved.json), and prints a markdown table of
Gymnasium's figures beside walker's.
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
from torch_fixtures import DdpgActor, SacActor, Td3Actor  # noqa: E402

SOLVED_MEAN = 300.0


class SacMean(torch.nn.Module):
    """CleanRL's SAC actor acting deterministically, as `walker eval` does: tanh of the mean."""

    def __init__(self, actor):
        super().__init__()
        self.actor = actor

    def forward(self, x):
        mean, _ = self.actor(x)
        return torch.tanh(mean) * self.actor.action_scale + self.actor.action_bias


def actor_from(algo, path):
    state = load_file(path)
    if algo == "sac":
        actor = SacActor(state["fc1.weight"].shape[1], state["fc_mean.weight"].shape[0],
                         state["fc1.weight"].shape[0], state["fc2.weight"].shape[0])
        actor.load_state_dict(state)
        return SacMean(actor).eval()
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


def solved_file(path):
    with open(path) as f:
        return json.load(f)


def folder_table(algo, folder):
    """Markdown rows: per run of `algo` in `folder`, each kept actor in walker and in Gymnasium."""
    runs = sorted(d for d in os.listdir(folder)
                  if d.startswith(f"{algo}-") and os.path.isfile(os.path.join(folder, d, "config.toml")))
    if not runs:
        raise SystemExit(f"gym_eval.py: --folder {folder}: no {algo} run folder in it")
    lines = ["| run | actor | walker (Debian Box2D 2.4.1): mean +- std, min | Gymnasium " + gym.__version__
             + " (Box2D 2.3.10): mean +- std, min, falls | solved in walker / Gymnasium |",
             "|---|---|---|---|---|"]
    for run in runs:
        d = os.path.join(folder, run)
        kept = [("final", "actor.safetensors", "solved.json"),
                ("best evaluation", "best-actor.safetensors", "solved-best.json")]
        for name, actor_file, solved in kept:
            actor_path = os.path.join(d, actor_file)
            if not os.path.isfile(actor_path):
                actor_path = os.path.join(d, "checkpoint", actor_file)
            if not os.path.isfile(actor_path) or not os.path.isfile(os.path.join(d, solved)):
                continue
            w = solved_file(os.path.join(d, solved))
            seed = w.get("seed", 1000)
            rets, falls = returns(actor_from(algo, actor_path), False, seed, w["episodes"])
            r = np.array(rets)
            yes = lambda ok: "yes" if ok else "no"
            lines.append(f"| {run} | {name} | {w['mean']:.1f} +- {w['std']:.1f}, {w['min']:.1f} | "
                         f"{r.mean():.1f} +- {r.std():.1f}, {r.min():.1f}, {falls} | "
                         f"{yes(w['mean'] >= SOLVED_MEAN)} / {yes(r.mean() >= SOLVED_MEAN)} |")
            print(lines[-1], file=sys.stderr, flush=True)
    return "\n".join(lines)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algo", choices=["td3", "ddpg", "sac"], required=True)
    p.add_argument("--actor", help="actor.safetensors")
    p.add_argument("--folder", help="a comparison's folder: every actor of its --algo runs, as a table")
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
    if (a.actor is None) == (a.folder is None):
        p.error("give one of --actor FILE and --folder DIR")
    if a.folder is not None:
        print(folder_table(a.algo, a.folder))
        return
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
