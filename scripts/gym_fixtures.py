#!/usr/bin/env python3
"""Writes the Gymnasium reference data the fidelity tests compare against (tests/data/gym/).

Needs `pip install "gymnasium[box2d]"` (Gymnasium 1.x, pybox2d 2.3.10, NumPy 2). Writes:

* courses.json    for a handful of seeds, normal and hardcore: terrain, obstacle fixtures (as
                  Box2D stores them, creation order), clouds, initial force, reset observation,
                  and the walker's mass data; each in a fresh env.
* heuristic.json  the heuristic's return, length and whether it fell (the -100 of a hull
                  contact or leaving the course), for seeds 0..199, normal and hardcore, each
                  in a fresh env, run like Gymnasium's demo loop (first action zero).
* episodes.json   whole recorded episodes (actions, observations, rewards, termination), with
                  random and heuristic actions, normal and hardcore: single episodes in a fresh
                  env, and sequences of episodes in one env seeded once (reset(seed), reset()).

Floats are written with repr(), which round-trips exactly.
"""
import json
import os
import sys

import gymnasium as gym
import numpy as np
from gymnasium.envs.box2d.bipedal_walker import BipedalWalkerHeuristics

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "data", "gym")
COURSE_SEEDS = [0, 1, 2, 3, 7, 42]
HEURISTIC_SEEDS = range(200)


def make(hardcore):
    return gym.make("BipedalWalkerHardcore-v3" if hardcore else "BipedalWalker-v3")


def floats(xs):
    return [float(x) for x in xs]


def floats32(xs):
    """float32 values as their shortest float32 decimal (parse them back as f32: exact)."""
    return [float(repr(np.float32(x)).removeprefix("np.float32(").removesuffix(")")) for x in xs]


def course(seed, hardcore):
    env = make(hardcore)
    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    created = list(reversed(u.terrain))
    obstacles = []
    for body in created:
        shape = body.fixtures[0].shape
        if len(shape.vertices) > 2:
            obstacles.append([[float(x), float(y)] for x, y in shape.vertices])
    # Replay the generator to recover the push: the env's stream after the course and clouds.
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))
    probe = make(hardcore).unwrapped
    probe.np_random = rng
    probe._generate_terrain(hardcore)
    probe._generate_clouds()
    force = float(rng.uniform(-5, 5))
    bodies = [u.hull] + list(u.legs)
    mass = [[float(b.mass), float(b.localCenter[0]), float(b.localCenter[1]), float(b.inertia)] for b in bodies]
    out = {
        "seed": seed,
        "hardcore": hardcore,
        "terrain_x": floats(u.terrain_x),
        "terrain_y": floats(u.terrain_y),
        "obstacles": obstacles,
        "clouds": [[[float(x), float(y)] for x, y in poly] for poly, _, _ in u.cloud_poly],
        "initial_force": force,
        "obs": floats32(obs),
        "mass": mass,
    }
    env.close()
    return out


def run_episode(env, policy, seed, rng):
    """One episode; `seed` None continues the env's stream. Returns the record."""
    obs, _ = env.reset(seed=seed)
    record = {"seed": seed, "reset_obs": floats32(obs), "actions": [], "obs": [], "rewards": [],
              "terminated": False, "truncated": False}
    heuristic = BipedalWalkerHeuristics()
    a = np.array([0.0, 0.0, 0.0, 0.0])
    total = 0.0
    while True:
        if policy == "random":
            a = rng.uniform(-1, 1, size=4).astype(np.float32)
        obs, r, terminated, truncated, _ = env.step(a)
        record["actions"].append(floats(a))
        record["obs"].append(floats32(obs))
        record["rewards"].append(float(r))
        total += float(r)
        if policy == "heuristic":
            a = heuristic.step_heuristic(obs)
        if terminated or truncated:
            record["terminated"] = bool(terminated)
            record["truncated"] = bool(truncated)
            break
    record["return"] = total
    record["steps"] = len(record["rewards"])
    return record


def heuristic_returns(hardcore):
    rows = []
    for seed in HEURISTIC_SEEDS:
        env = make(hardcore)
        rec = run_episode(env, "heuristic", seed, None)
        fell = rec["terminated"] and rec["rewards"][-1] == -100.0
        rows.append({"seed": seed, "return": rec["return"], "steps": rec["steps"], "fell": fell})
        env.close()
    return rows


def episodes():
    sets = []
    # Single episodes, each in a fresh env.
    for name, policy, hardcore, seed in [
        ("heuristic-normal-1", "heuristic", False, 1),
        ("heuristic-hardcore-2", "heuristic", True, 2),
        ("random-normal-3", "random", False, 3),
        ("random-hardcore-4", "random", True, 4),
    ]:
        env = make(hardcore)
        rng = np.random.default_rng(1000 + seed)
        sets.append({"name": name, "policy": policy, "hardcore": hardcore, "seed": seed,
                     "episodes": [run_episode(env, policy, seed, rng)]})
        env.close()
    # Sequences in one env seeded once, as a training loop runs it.
    for name, policy, hardcore, seed, count in [
        ("random-normal-seq-5", "random", False, 5, 4),
        ("heuristic-hardcore-seq-6", "heuristic", True, 6, 3),
    ]:
        env = make(hardcore)
        rng = np.random.default_rng(1000 + seed)
        eps = [run_episode(env, policy, seed if k == 0 else None, rng) for k in range(count)]
        sets.append({"name": name, "policy": policy, "hardcore": hardcore, "seed": seed, "episodes": eps})
        env.close()
    return sets


def write(name, data):
    path = os.path.join(OUT, name)
    with open(path, "w") as f:
        json.dump(data, f, separators=(",", ":"))
        f.write("\n")
    print(f"wrote {os.path.normpath(path)} ({os.path.getsize(path)} bytes)")


def main():
    os.makedirs(OUT, exist_ok=True)
    meta = {"gymnasium": gym.__version__, "numpy": np.__version__, "python": sys.version.split()[0]}
    write("courses.json", {"meta": meta, "courses": [course(s, h) for h in (False, True) for s in COURSE_SEEDS]})
    write("heuristic.json", {"meta": meta, "normal": heuristic_returns(False), "hardcore": heuristic_returns(True)})
    if "--no-episodes" not in sys.argv:
        write("episodes.json", {"meta": meta, "sets": episodes()})


if __name__ == "__main__":
    main()
