#!/usr/bin/env python3
"""Times the study's TD3 and DDPG updates in PyTorch, single-threaded, batch 100, on random
data, and SAC's (CleanRL's sac_continuous_action.py update on the `paper` preset: 256-256,
batch 256, the temperature learned): the same work `walker bench learner` times (listings
8.7 and 8.14, their networks and optimizers). Prints JSON {"td3_ms_per_update",
"ddpg_ms_per_update", "sac_ms_per_update", "torch", "threads"}: each the mean over every timed
update, and beside it "*_best_ms_per_update", the fastest block of 10 updates (as `walker
bench learner` times them; on a shared host the mean wanders with its slow minutes), and
"*_mflop_per_update", the FLOPs of PyTorch's matrix products in an update (two updates
counted by torch's FlopCounterMode, halved: TD3's actor learns every other one), which
`walker bench learner` prints for its own.

    python3 scripts/bench_torch.py [--updates 400] [--threads 1]
"""
import argparse
import copy
import json
import os
import sys
import time

import torch
import torch.nn.functional as F
from torch.utils.flop_counter import FlopCounterMode

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from torch_fixtures import (DdpgActor, DdpgCritic, SacActor, SoftQNetwork, Td3Actor, Td3Critic,  # noqa: E402
                            td3_init)


def batch(n=100):
    return (torch.randn(n, 24), torch.rand(n, 4) * 2 - 1, torch.rand(n, 1) * 2 - 1, torch.randn(n, 24),
            (torch.rand(n, 1) < 0.02).float())


class Td3:
    def __init__(self):
        self.actor = Td3Actor(24, 4)
        self.actor.apply(td3_init)
        self.actor_target = copy.deepcopy(self.actor)
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=1e-3)
        self.critic = Td3Critic(24, 4)
        self.critic.apply(td3_init)
        self.critic_target = copy.deepcopy(self.critic)
        self.critic_optimizer = torch.optim.Adam(self.critic.parameters(), lr=1e-3)
        self.total_it = 0

    def train(self, b, discount=0.99, tau=0.005, policy_noise=0.2, noise_clip=0.5, policy_freq=2):
        self.total_it += 1
        state, action, reward, next_state, done = b
        with torch.no_grad():
            noise = (torch.randn_like(action) * policy_noise).clamp(-noise_clip, noise_clip)
            next_action = (self.actor_target(next_state) + noise).clamp(-1, 1)
            tq1, tq2 = self.critic_target(next_state, next_action)
            target_q = reward + (1 - done) * discount * torch.min(tq1, tq2)
        q1, q2 = self.critic(state, action)
        critic_loss = F.mse_loss(q1, target_q) + F.mse_loss(q2, target_q)
        self.critic_optimizer.zero_grad()
        critic_loss.backward()
        self.critic_optimizer.step()
        if self.total_it % policy_freq == 0:
            actor_loss = -self.critic(state, self.actor(state))[0].mean()
            self.actor_optimizer.zero_grad()
            actor_loss.backward()
            self.actor_optimizer.step()
            for p, t in zip(self.critic.parameters(), self.critic_target.parameters()):
                t.data.copy_(tau * p.data + (1 - tau) * t.data)
            for p, t in zip(self.actor.parameters(), self.actor_target.parameters()):
                t.data.copy_(tau * p.data + (1 - tau) * t.data)


class Ddpg:
    def __init__(self):
        self.actor_local = DdpgActor(24, 4)
        self.actor_target = DdpgActor(24, 4)
        self.actor_optimizer = torch.optim.Adam(self.actor_local.parameters(), lr=1e-4)
        self.critic_local = DdpgCritic(24, 4)
        self.critic_target = DdpgCritic(24, 4)
        self.critic_optimizer = torch.optim.Adam(self.critic_local.parameters(), lr=1e-3, weight_decay=0.001)

    def learn(self, b, gamma=0.99, tau=0.001):
        states, actions, rewards, next_states, dones = b
        actions_next = self.actor_target(next_states)
        q_targets_next = self.critic_target(next_states, actions_next)
        q_targets = rewards + (gamma * q_targets_next * (1 - dones))
        q_expected = self.critic_local(states, actions)
        critic_loss = F.mse_loss(q_expected, q_targets)
        self.critic_optimizer.zero_grad()
        critic_loss.backward()
        self.critic_optimizer.step()
        actions_pred = self.actor_local(states)
        actor_loss = -self.critic_local(states, actions_pred).mean()
        self.actor_optimizer.zero_grad()
        actor_loss.backward()
        self.actor_optimizer.step()
        for local, target in ((self.critic_local, self.critic_target), (self.actor_local, self.actor_target)):
            for t, p in zip(target.parameters(), local.parameters()):
                t.data.copy_(tau * p.data + (1.0 - tau) * t.data)


class Sac:
    """CleanRL's update, one actor and temperature step per critic step (policy_frequency 1),
    the noise drawn by rsample as CleanRL does."""

    def __init__(self):
        self.actor = SacActor(24, 4)
        self.qf1, self.qf2 = SoftQNetwork(24, 4), SoftQNetwork(24, 4)
        self.qf1_target, self.qf2_target = copy.deepcopy(self.qf1), copy.deepcopy(self.qf2)
        self.q_optimizer = torch.optim.Adam(list(self.qf1.parameters()) + list(self.qf2.parameters()), lr=1e-3)
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=3e-4)
        self.log_alpha = torch.zeros(1, requires_grad=True)
        self.a_optimizer = torch.optim.Adam([self.log_alpha], lr=1e-3)

    def train(self, b, gamma=0.99, tau=0.005, target_entropy=-4.0):
        state, action, reward, next_state, done = b
        alpha = self.log_alpha.exp().item()
        with torch.no_grad():
            next_a, next_lp, _ = self.actor.get_action(next_state, torch.randn_like(action))
            min_next = torch.min(self.qf1_target(next_state, next_a), self.qf2_target(next_state, next_a)) - alpha * next_lp
            target = reward + (1 - done) * gamma * min_next
        qf_loss = F.mse_loss(self.qf1(state, action), target) + F.mse_loss(self.qf2(state, action), target)
        self.q_optimizer.zero_grad()
        qf_loss.backward()
        self.q_optimizer.step()
        pi, log_pi, _ = self.actor.get_action(state, torch.randn_like(action))
        actor_loss = (alpha * log_pi - torch.min(self.qf1(state, pi), self.qf2(state, pi))).mean()
        self.actor_optimizer.zero_grad()
        actor_loss.backward()
        self.actor_optimizer.step()
        alpha_loss = (-self.log_alpha.exp() * (log_pi.detach() + target_entropy)).mean()
        self.a_optimizer.zero_grad()
        alpha_loss.backward()
        self.a_optimizer.step()
        with torch.no_grad():
            for net, target_net in ((self.qf1, self.qf1_target), (self.qf2, self.qf2_target)):
                for p, t in zip(net.parameters(), target_net.parameters()):
                    t.data.copy_(tau * p.data + (1 - tau) * t.data)


BLOCK = 10


def time_it(step, n, warmup=20):
    """(mean, best) milliseconds per update: over all n, and of the fastest block of BLOCK."""
    for _ in range(warmup):
        step()
    total, best, done = 0.0, float("inf"), 0
    while done < n:
        block = min(BLOCK, n - done)
        start = time.perf_counter()
        for _ in range(block):
            step()
        ms = (time.perf_counter() - start) * 1e3
        total += ms
        # A short last block counts only when it is the only one (as walker bench learner).
        if block == BLOCK or done == 0:
            best = min(best, ms / block)
        done += block
    return total / n, best


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--updates", type=int, default=400)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    b = batch()
    td3 = Td3()
    ddpg = Ddpg()
    sac = Sac()
    b256 = batch(256)
    result = {}
    for name, step, n in (
        ("td3", lambda: td3.train(b), args.updates),
        ("ddpg", lambda: ddpg.learn(b), max(1, args.updates // 2)),
        ("sac", lambda: sac.train(b256), max(1, args.updates // 2)),
    ):
        with FlopCounterMode(display=False) as flops:
            step()
            step()
        result[f"{name}_mflop_per_update"] = flops.get_total_flops() / 2 / 1e6
        mean, best = time_it(step, n)
        result[f"{name}_ms_per_update"] = mean
        result[f"{name}_best_ms_per_update"] = best
    result["torch"] = torch.__version__
    result["threads"] = torch.get_num_threads()
    print(json.dumps(result))


if __name__ == "__main__":
    main()
