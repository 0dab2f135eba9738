#!/usr/bin/env python3
"""Writes PyTorch reference data for the hand-written networks (tests/data/torch/).

Needs `pip install torch safetensors` (CPU is enough). For fixed weights and inputs it records
outputs, gradients and two Adam steps of every layer and of the study's four networks, as
their listings define them (dissertation listings 8.3, 8.4, 8.10, 8.11), plus a TD3 actor
state_dict saved with `safetensors.torch.save_file`, as a PyTorch user would, with the
actions PyTorch computes for some observations.

Each file holds: `param.<name>` (initial state_dict entries, buffers included), `in.<x>`
(inputs), `grad_out.<y>` (upstream gradients: the loss is sum(output * grad_out)), `out.<y>`,
`grad.<name>` (parameter gradients), `grad_in.<x>` (input gradients), `step1.<name>` and
`step2.<name>` (parameters after one and two Adam steps of the same forward/backward), and
`after.<buffer>` (BatchNorm running statistics after the first forward).

`td3_update` and `ddpg_update` are whole learner updates, two consecutive calls each, batch
100 with mixed `done` flags, as the listings' `train`/`learn` methods compute them (TD3's
target smoothing noise drawn here with `randn` and stored, so both sides use the same draws):
`init.<net>.<name>` for the four networks (targets set apart from their networks, so that a
target read from the wrong network shows), `b<k>.<obs|action|reward|next_obs|done>` and
`b<k>.z` for call k, then after each call every network's state dict `after<k>.<net>.<name>`,
both optimizers' moments `adam<k>.<actor|critic>.<name>.<exp_avg|exp_avg_sq>` and the losses
`loss<k>.<critic|mean_q|actor>`. The soft-update rate is larger than the study's (metadata
`tau`) so that a wrong soft update moves the targets by more than the tolerance.

`sac_update` is the same for SAC on CleanRL's modules (`sac_actor_state` a CleanRL actor as
saved, with its deterministic actions in `sac_actor_io`): the sampling noise of both samples
given (`b<k>.eps_next`, `b<k>.eps`), the temperature's parameter `log_alpha` and its optimizer
`alpha` beside the actor's and the critics' (`critic.qf1.*`, `critic.qf2.*`).
"""
import copy
import math
import os
import zlib

import torch
import torch.nn as nn
import torch.nn.functional as F
from safetensors.torch import save_file

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "data", "torch")
torch.set_default_dtype(torch.float32)


# --- the study's networks, as its listings write them -------------------------------------

class DdpgActor(nn.Module):
    def __init__(self, state_size, action_size, fc_units=600, fc1_units=300):
        super().__init__()
        self.fc1 = nn.Linear(state_size, fc_units)
        self.fc2 = nn.Linear(fc_units, fc1_units)
        self.fc3 = nn.Linear(fc1_units, action_size)
        self.bn1 = nn.BatchNorm1d(fc_units)
        self.bn2 = nn.BatchNorm1d(fc1_units)
        self.fc2.weight.data.uniform_(-1.5e-3, 1.5e-3)
        self.fc3.weight.data.uniform_(-3e-3, 3e-3)

    def forward(self, state):
        x = F.relu(self.bn1(self.fc1(state)))
        x = F.relu(self.bn2(self.fc2(x)))
        return torch.tanh(self.fc3(x))


class DdpgCritic(nn.Module):
    def __init__(self, state_size, action_size, fcs1_units=600, fcs2_units=300, fca1_units=300):
        super().__init__()
        self.fcs1 = nn.Linear(state_size, fcs1_units)
        self.fcs2 = nn.Linear(fcs1_units, fcs2_units)
        self.fca1 = nn.Linear(action_size, fca1_units)
        self.fc1 = nn.Linear(fcs2_units, 1)
        self.bn1 = nn.BatchNorm1d(fcs1_units)
        self.fcs2.weight.data.uniform_(-1.5e-3, 1.5e-3)
        self.fc1.weight.data.uniform_(-3e-3, 3e-3)

    def forward(self, state, action):
        xs = F.relu(self.bn1(self.fcs1(state)))
        xs = self.fcs2(xs)
        xa = self.fca1(action)
        x = F.relu(torch.add(xs, xa))
        return self.fc1(x)


class Td3Actor(nn.Module):
    def __init__(self, state_size, action_size, max_action=1.0, fc1=256, fc2=256):
        super().__init__()
        self.fc1 = nn.Linear(state_size, fc1)
        self.fc2 = nn.Linear(fc1, fc2)
        self.mu = nn.Linear(fc2, action_size)
        self.max_action = max_action

    def forward(self, state):
        x = F.relu(self.fc1(state))
        x = F.relu(self.fc2(x))
        return self.max_action * torch.tanh(self.mu(x))


class Td3Critic(nn.Module):
    def __init__(self, state_size, action_size, fc1=256, fc2=256):
        super().__init__()
        self.l1 = nn.Linear(state_size + action_size, fc1)
        self.l2 = nn.Linear(fc1, fc2)
        self.l3 = nn.Linear(fc2, 1)
        self.l4 = nn.Linear(state_size + action_size, fc1)
        self.l5 = nn.Linear(fc1, fc2)
        self.l6 = nn.Linear(fc2, 1)

    def forward(self, state, action):
        x = torch.cat([state, action], dim=1)
        q1 = self.l3(F.relu(self.l2(F.relu(self.l1(x)))))
        q2 = self.l6(F.relu(self.l5(F.relu(self.l4(x)))))
        return q1, q2


def td3_init(module):
    for layer in module.modules():
        if type(layer) is nn.Linear:
            nn.init.xavier_normal_(layer.weight)
            layer.bias.data.fill_(0.01)


# --- recording ------------------------------------------------------------------------------

def as_tuple(y):
    return y if isinstance(y, tuple) else (y,)


def record(name, module, inputs, out_names, lr, weight_decay=0.0, decoupled=False, train=True):
    """Forward, backward with random upstream gradients, two Adam steps; writes one file."""
    g = torch.Generator().manual_seed(zlib.crc32(name.encode()))
    data = {}
    for k, v in module.state_dict().items():
        data[f"param.{k}"] = v.detach().clone()
    ins = {k: v.clone().requires_grad_(True) for k, v in inputs.items()}
    for k, v in inputs.items():
        data[f"in.{k}"] = v.clone()
    module.train(train)
    outs = as_tuple(module(*ins.values()))
    grads_out = {n: torch.randn(o.shape, generator=g) for n, o in zip(out_names, outs)}
    for n, o in zip(out_names, outs):
        data[f"out.{n}"] = o.detach().clone()
        data[f"grad_out.{n}"] = grads_out[n]
    for k, v in module.state_dict().items():
        if "running" in k or "num_batches" in k:
            data[f"after.{k}"] = v.detach().clone()
    loss = sum((o * grads_out[n]).sum() for n, o in zip(out_names, outs))
    module.zero_grad()
    loss.backward()
    for k, p in module.named_parameters():
        data[f"grad.{k}"] = p.grad.detach().clone()
    for k, v in ins.items():
        data[f"grad_in.{k}"] = v.grad.detach().clone()
    if len(out_names) == 2:
        # The actor learns through Q1 alone: dQ1/dinput for the first head's loss.
        probe = copy.deepcopy(module)
        q1_ins = {k: v.detach().clone().requires_grad_(True) for k, v in inputs.items()}
        q1 = as_tuple(probe(*q1_ins.values()))[0]
        (q1 * grads_out[out_names[0]]).sum().backward()
        for k, v in q1_ins.items():
            data[f"grad_in_q1.{k}"] = v.grad.detach().clone()
    if any(True for _ in module.parameters()):
        opt_cls = torch.optim.AdamW if decoupled else torch.optim.Adam
        opt = opt_cls(module.parameters(), lr=lr, weight_decay=weight_decay)
        for step in (1, 2):
            if step == 2:
                module.zero_grad()
                outs = as_tuple(module(*[v.detach() for v in ins.values()]))
                sum((o * grads_out[n]).sum() for n, o in zip(out_names, outs)).backward()
            opt.step()
            for k, p in module.named_parameters():
                data[f"step{step}.{k}"] = p.detach().clone()
    data = {k: v.contiguous() for k, v in data.items()}
    save_file(data, os.path.join(OUT, f"{name}.safetensors"),
              metadata={"lr": repr(lr), "weight_decay": repr(weight_decay), "decoupled": str(decoupled),
                        "train": str(train), "torch": torch.__version__})
    print(f"wrote {name}.safetensors ({len(data)} tensors)")


# --- whole updates ------------------------------------------------------------------------

def soft_update(local, target, tau):
    for t, l in zip(target.parameters(), local.parameters()):
        t.data.copy_(tau * l.data + (1.0 - tau) * t.data)


def set_apart(target, scale, g):
    with torch.no_grad():
        for p in target.parameters():
            p.add_(scale * torch.randn(p.shape, generator=g))


def update_batch(g, n=100):
    return {
        "obs": torch.randn(n, 24, generator=g),
        "action": torch.rand(n, 4, generator=g) * 2 - 1,
        "reward": torch.randn(n, 1, generator=g),
        "next_obs": torch.randn(n, 24, generator=g),
        # Mixed flags: about a third of the transitions stop bootstrapping.
        "done": (torch.rand(n, 1, generator=g) < 0.35).float(),
        "z": torch.randn(n, 4, generator=g),
    }


def record_networks(data, tag, nets, opts):
    for role, net in nets.items():
        for k, v in net.state_dict().items():
            data[f"{tag}.{role}.{k}"] = v.detach().clone()
    for role, (net, opt) in opts.items():
        for k, p in net.named_parameters():
            st = opt.state[p]
            data[f"adam{tag[5:]}.{role}.{k}.exp_avg"] = st["exp_avg"].detach().clone()
            data[f"adam{tag[5:]}.{role}.{k}.exp_avg_sq"] = st["exp_avg_sq"].detach().clone()


def td3_update():
    """Listing 8.13's `train`, two iterations: the first updates the critics alone, the
    second also the actor (through Q1) and both targets."""
    g = torch.Generator().manual_seed(11)
    torch.manual_seed(11)
    gamma, tau, policy_noise, noise_clip, delay, lr = 0.99, 0.3, 0.2, 0.5, 2, 1e-3
    actor, critic = Td3Actor(24, 4, fc1=32, fc2=24), Td3Critic(24, 4, fc1=32, fc2=24)
    td3_init(actor)
    td3_init(critic)
    actor_t, critic_t = copy.deepcopy(actor), copy.deepcopy(critic)
    set_apart(actor_t, 0.05, g)
    set_apart(critic_t, 0.05, g)
    a_opt = torch.optim.Adam(actor.parameters(), lr=lr)
    c_opt = torch.optim.Adam(critic.parameters(), lr=lr)
    nets = {"actor": actor, "actor_target": actor_t, "critic": critic, "critic_target": critic_t}
    data = {}
    record_networks(data, "init", nets, {})
    for it in (1, 2):
        b = update_batch(g)
        for k, v in b.items():
            data[f"b{it}.{k}"] = v.clone()
        with torch.no_grad():
            noise = (b["z"] * policy_noise).clamp(-noise_clip, noise_clip)
            next_action = (actor_t(b["next_obs"]) + noise).clamp(-1.0, 1.0)
            tq1, tq2 = critic_t(b["next_obs"], next_action)
            target_q = b["reward"] + (1.0 - b["done"]) * gamma * torch.min(tq1, tq2)
        q1, q2 = critic(b["obs"], b["action"])
        critic_loss = F.mse_loss(q1, target_q) + F.mse_loss(q2, target_q)
        c_opt.zero_grad()
        critic_loss.backward()
        c_opt.step()
        data[f"loss{it}.critic"] = critic_loss.detach().reshape(1)
        data[f"loss{it}.mean_q"] = q1.detach().mean().reshape(1)
        if it % delay == 0:
            actor_loss = -critic(b["obs"], actor(b["obs"]))[0].mean()
            a_opt.zero_grad()
            actor_loss.backward()
            a_opt.step()
            soft_update(critic, critic_t, tau)
            soft_update(actor, actor_t, tau)
            data[f"loss{it}.actor"] = actor_loss.detach().reshape(1)
        opts = {"critic": (critic, c_opt)}
        if it % delay == 0:
            opts["actor"] = (actor, a_opt)
        record_networks(data, f"after{it}", nets, opts)
    save_file({k: v.contiguous() for k, v in data.items()}, os.path.join(OUT, "td3_update.safetensors"),
              metadata={"gamma": repr(gamma), "tau": repr(tau), "policy_noise": repr(policy_noise),
                        "noise_clip": repr(noise_clip), "policy_delay": str(delay), "actor_lr": repr(lr),
                        "critic_lr": repr(lr), "critic_weight_decay": "0.0", "hidden": "32,24",
                        "torch": torch.__version__})
    print(f"wrote td3_update.safetensors ({len(data)} tensors)")


def ddpg_update():
    """Listing 8.5's `learn`, two calls: critic with L2 weight decay, actor, both soft updates;
    every network in train mode (the listing never calls eval() on the targets), so each
    forward moves the batch-norm running statistics."""
    g = torch.Generator().manual_seed(12)
    torch.manual_seed(12)
    gamma, tau, actor_lr, critic_lr, wd = 0.99, 0.2, 1e-4, 1e-3, 0.001
    actor, critic = DdpgActor(24, 4, 60, 30), DdpgCritic(24, 4, 60, 30, 30)
    actor_t, critic_t = DdpgActor(24, 4, 60, 30), DdpgCritic(24, 4, 60, 30, 30)
    actor_t.load_state_dict(actor.state_dict())
    critic_t.load_state_dict(critic.state_dict())
    set_apart(actor_t, 0.05, g)
    set_apart(critic_t, 0.05, g)
    a_opt = torch.optim.Adam(actor.parameters(), lr=actor_lr)
    c_opt = torch.optim.Adam(critic.parameters(), lr=critic_lr, weight_decay=wd)
    nets = {"actor": actor, "actor_target": actor_t, "critic": critic, "critic_target": critic_t}
    for n in nets.values():
        n.train()
    data = {}
    record_networks(data, "init", nets, {})
    for it in (1, 2):
        b = update_batch(g)
        for k, v in b.items():
            data[f"b{it}.{k}"] = v.clone()
        actions_next = actor_t(b["next_obs"])
        q_targets_next = critic_t(b["next_obs"], actions_next).detach()
        q_targets = b["reward"] + gamma * q_targets_next * (1 - b["done"])
        q_expected = critic(b["obs"], b["action"])
        critic_loss = F.mse_loss(q_expected, q_targets)
        c_opt.zero_grad()
        critic_loss.backward()
        c_opt.step()
        actions_pred = actor(b["obs"])
        actor_loss = -critic(b["obs"], actions_pred).mean()
        a_opt.zero_grad()
        actor_loss.backward()
        a_opt.step()
        soft_update(critic, critic_t, tau)
        soft_update(actor, actor_t, tau)
        data[f"loss{it}.critic"] = critic_loss.detach().reshape(1)
        data[f"loss{it}.mean_q"] = q_expected.detach().mean().reshape(1)
        data[f"loss{it}.actor"] = actor_loss.detach().reshape(1)
        record_networks(data, f"after{it}", nets, {"actor": (actor, a_opt), "critic": (critic, c_opt)})
    save_file({k: v.contiguous() for k, v in data.items()}, os.path.join(OUT, "ddpg_update.safetensors"),
              metadata={"gamma": repr(gamma), "tau": repr(tau), "policy_noise": "0.0", "noise_clip": "0.0",
                        "policy_delay": "1", "actor_lr": repr(actor_lr), "critic_lr": repr(critic_lr),
                        "critic_weight_decay": repr(wd), "hidden": "60,30", "torch": torch.__version__})
    print(f"wrote ddpg_update.safetensors ({len(data)} tensors)")


# --- SAC, with CleanRL's modules (sac_continuous_action.py) ---------------------------------

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


class SoftQNetwork(nn.Module):
    def __init__(self, obs=24, act=4, fc1=256, fc2=256):
        super().__init__()
        self.fc1 = nn.Linear(obs + act, fc1)
        self.fc2 = nn.Linear(fc1, fc2)
        self.fc3 = nn.Linear(fc2, 1)

    def forward(self, x, a):
        x = torch.cat([x, a], 1)
        x = F.relu(self.fc1(x))
        x = F.relu(self.fc2(x))
        return self.fc3(x)


class SacActor(nn.Module):
    """CleanRL's `Actor`, for BipedalWalker's [-1, 1] box (scale 1, bias 0)."""

    def __init__(self, obs=24, act=4, fc1=256, fc2=256):
        super().__init__()
        self.fc1 = nn.Linear(obs, fc1)
        self.fc2 = nn.Linear(fc1, fc2)
        self.fc_mean = nn.Linear(fc2, act)
        self.fc_logstd = nn.Linear(fc2, act)
        self.register_buffer("action_scale", torch.ones(act))
        self.register_buffer("action_bias", torch.zeros(act))

    def forward(self, x):
        x = F.relu(self.fc1(x))
        x = F.relu(self.fc2(x))
        mean = self.fc_mean(x)
        log_std = torch.tanh(self.fc_logstd(x))
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (log_std + 1)
        return mean, log_std

    def get_action(self, x, eps):
        """CleanRL's `get_action` with the reparameterisation noise given (its `rsample`
        draws it), and the tanh correction in its exact form 2 (log 2 - u - softplus(-2u))
        instead of CleanRL's log(1 - tanh(u)^2 + 1e-6), which differs by up to 1e-6 / (1 -
        a^2) per dimension: walker computes the exact form."""
        mean, log_std = self(x)
        std = log_std.exp()
        x_t = mean + std * eps
        y_t = torch.tanh(x_t)
        action = y_t * self.action_scale + self.action_bias
        log_prob = -0.5 * eps.pow(2) - log_std - 0.5 * math.log(2 * math.pi)
        log_prob = log_prob - 2.0 * (math.log(2.0) - x_t - F.softplus(-2.0 * x_t))
        return action, log_prob.sum(1, keepdim=True), torch.tanh(mean) * self.action_scale + self.action_bias


def sac_update():
    """Two SAC updates as walker makes them, on CleanRL's modules: the soft target from the
    next states' sample, both heads' MSE through one Adam (CleanRL's q_optimizer), the actor
    through the updated critics (the smaller head), the temperature with CleanRL's loss
    -exp(log_alpha) (log pi + target entropy) on the actor step's sample (held fixed, as
    Stable-Baselines3 samples once), then the critics' target by tau. Noise `b<k>.eps_next`
    and `b<k>.eps` is given."""
    g = torch.Generator().manual_seed(13)
    torch.manual_seed(13)
    gamma, tau, actor_lr, critic_lr, alpha_lr, target_entropy = 0.99, 0.3, 3e-4, 1e-3, 1e-3, -4.0
    actor = SacActor(24, 4, 32, 24)
    qf1, qf2 = SoftQNetwork(24, 4, 32, 24), SoftQNetwork(24, 4, 32, 24)
    qf1_t, qf2_t = copy.deepcopy(qf1), copy.deepcopy(qf2)
    set_apart(qf1_t, 0.05, g)
    set_apart(qf2_t, 0.05, g)
    log_alpha = torch.full((1,), -0.3, requires_grad=True)
    a_opt = torch.optim.Adam(actor.parameters(), lr=actor_lr)
    q_opt = torch.optim.Adam(list(qf1.parameters()) + list(qf2.parameters()), lr=critic_lr)
    alpha_opt = torch.optim.Adam([log_alpha], lr=alpha_lr)

    def record(tag, moments):
        for k, v in actor.state_dict().items():
            data[f"{tag}.actor.{k}"] = v.detach().clone()
        for head, net in (("qf1", qf1), ("qf2", qf2)):
            for k, v in net.state_dict().items():
                data[f"{tag}.critic.{head}.{k}"] = v.detach().clone()
        for head, net in (("qf1", qf1_t), ("qf2", qf2_t)):
            for k, v in net.state_dict().items():
                data[f"{tag}.critic_target.{head}.{k}"] = v.detach().clone()
        data[f"{tag}.log_alpha.log_alpha"] = log_alpha.detach().clone()
        if moments:
            n = tag[5:]
            for name, opt, named in (
                ("actor", a_opt, list(actor.named_parameters())),
                ("critic", q_opt, [(f"qf1.{k}", p) for k, p in qf1.named_parameters()]
                 + [(f"qf2.{k}", p) for k, p in qf2.named_parameters()]),
                ("alpha", alpha_opt, [("log_alpha", log_alpha)]),
            ):
                for k, p in named:
                    st = opt.state[p]
                    data[f"adam{n}.{name}.{k}.exp_avg"] = st["exp_avg"].detach().clone()
                    data[f"adam{n}.{name}.{k}.exp_avg_sq"] = st["exp_avg_sq"].detach().clone()

    data = {}
    record("init", False)
    for it in (1, 2):
        b = update_batch(g)
        b["eps_next"] = torch.randn(100, 4, generator=g)
        b["eps"] = torch.randn(100, 4, generator=g)
        del b["z"]
        for k, v in b.items():
            data[f"b{it}.{k}"] = v.clone()
        alpha = log_alpha.exp().item()
        with torch.no_grad():
            next_a, next_lp, _ = actor.get_action(b["next_obs"], b["eps_next"])
            min_next = torch.min(qf1_t(b["next_obs"], next_a), qf2_t(b["next_obs"], next_a)) - alpha * next_lp
            target = b["reward"] + (1.0 - b["done"]) * gamma * min_next
        q1, q2 = qf1(b["obs"], b["action"]), qf2(b["obs"], b["action"])
        qf_loss = F.mse_loss(q1, target) + F.mse_loss(q2, target)
        q_opt.zero_grad()
        qf_loss.backward()
        q_opt.step()
        pi, log_pi, _ = actor.get_action(b["obs"], b["eps"])
        min_pi = torch.min(qf1(b["obs"], pi), qf2(b["obs"], pi))
        actor_loss = (alpha * log_pi - min_pi).mean()
        a_opt.zero_grad()
        actor_loss.backward()
        a_opt.step()
        alpha_loss = (-log_alpha.exp() * (log_pi.detach() + target_entropy)).mean()
        alpha_opt.zero_grad()
        alpha_loss.backward()
        alpha_opt.step()
        with torch.no_grad():
            soft_update(qf1, qf1_t, tau)
            soft_update(qf2, qf2_t, tau)
        data[f"loss{it}.critic"] = qf_loss.detach().reshape(1)
        data[f"loss{it}.mean_q"] = q1.detach().mean().reshape(1)
        data[f"loss{it}.actor"] = actor_loss.detach().reshape(1)
        data[f"loss{it}.alpha"] = torch.tensor([alpha], dtype=torch.float32)
        data[f"loss{it}.mean_log_prob"] = log_pi.detach().mean().reshape(1)
        record(f"after{it}", True)
    save_file({k: v.contiguous() for k, v in data.items()}, os.path.join(OUT, "sac_update.safetensors"),
              metadata={"gamma": repr(gamma), "tau": repr(tau), "actor_lr": repr(actor_lr),
                        "critic_lr": repr(critic_lr), "alpha_lr": repr(alpha_lr),
                        "target_entropy": repr(target_entropy), "initial_log_alpha": "-0.3",
                        "hidden": "32,24", "torch": torch.__version__})
    print(f"wrote sac_update.safetensors ({len(data)} tensors)")


class Act(nn.Module):
    def __init__(self, f):
        super().__init__()
        self.f = f

    def forward(self, x):
        return self.f(x)


def main():
    os.makedirs(OUT, exist_ok=True)
    torch.manual_seed(0)
    x = torch.randn(6, 5)
    record("linear", nn.Linear(5, 7), {"x": x}, ["y"], lr=1e-2)
    record("linear_l2", nn.Linear(5, 7), {"x": x}, ["y"], lr=1e-2, weight_decay=0.1)
    record("linear_adamw", nn.Linear(5, 7), {"x": x}, ["y"], lr=1e-2, weight_decay=0.1, decoupled=True)
    record("relu", Act(F.relu), {"x": torch.randn(4, 9)}, ["y"], lr=0.0)
    record("tanh", Act(torch.tanh), {"x": torch.randn(4, 9)}, ["y"], lr=0.0)
    for mode in ("train", "eval"):
        bn = nn.BatchNorm1d(6)
        with torch.no_grad():
            bn.weight.uniform_(0.5, 1.5)
            bn.bias.uniform_(-0.5, 0.5)
            bn.running_mean.uniform_(-0.3, 0.3)
            bn.running_var.uniform_(0.5, 1.5)
        record(f"batchnorm_{mode}", bn, {"x": 2.0 * torch.randn(8, 6) + 0.5}, ["y"], lr=1e-2, train=(mode == "train"))

    batch = 16
    obs = torch.randn(batch, 24)
    act = torch.rand(batch, 4) * 2 - 1
    # The study's networks with their structure, initialisation and learning rates, at a
    # tenth of their width to keep the files small (the widths are arguments on both sides).
    torch.manual_seed(1)
    actor = Td3Actor(24, 4, fc1=32, fc2=24)
    td3_init(actor)
    record("td3_actor", actor, {"obs": obs}, ["action"], lr=1e-3)
    critic = Td3Critic(24, 4, fc1=32, fc2=24)
    td3_init(critic)
    record("td3_critic", critic, {"obs": obs, "action": act}, ["q1", "q2"], lr=1e-3)
    torch.manual_seed(2)
    record("ddpg_actor", DdpgActor(24, 4, 60, 30), {"obs": obs}, ["action"], lr=1e-4)
    record("ddpg_critic", DdpgCritic(24, 4, 60, 30, 30), {"obs": obs, "action": act}, ["q"], lr=1e-3, weight_decay=0.001)

    # A TD3 actor as a PyTorch user saves it, and the actions PyTorch gives.
    torch.manual_seed(3)
    actor = Td3Actor(24, 4)
    td3_init(actor)
    save_file({k: v.contiguous() for k, v in actor.state_dict().items()}, os.path.join(OUT, "td3_actor_state.safetensors"))
    probe = torch.randn(32, 24)
    with torch.no_grad():
        save_file({"obs": probe, "action": actor(probe)}, os.path.join(OUT, "td3_actor_io.safetensors"))
    # And a DDPG actor (batch-norm buffers, num_batches_tracked included), in eval mode.
    torch.manual_seed(4)
    ddpg = DdpgActor(24, 4)
    ddpg.train()
    with torch.no_grad():
        for _ in range(3):
            ddpg(torch.randn(64, 24) * 2)
    ddpg.eval()
    save_file({k: v.contiguous() for k, v in ddpg.state_dict().items()}, os.path.join(OUT, "ddpg_actor_state.safetensors"))
    with torch.no_grad():
        save_file({"obs": probe, "action": ddpg(probe)}, os.path.join(OUT, "ddpg_actor_io.safetensors"))
    print("wrote td3/ddpg actor state dicts and their actions")
    # A SAC actor as CleanRL's `Actor` saves it (buffers included), and its deterministic
    # actions (get_action's third output, tanh of the mean).
    torch.manual_seed(5)
    sac = SacActor(24, 4)
    save_file({k: v.contiguous() for k, v in sac.state_dict().items()}, os.path.join(OUT, "sac_actor_state.safetensors"))
    with torch.no_grad():
        _, _, mean = sac.get_action(probe, torch.zeros(32, 4))
        save_file({"obs": probe, "action": mean}, os.path.join(OUT, "sac_actor_io.safetensors"))
    td3_update()
    ddpg_update()
    sac_update()


if __name__ == "__main__":
    main()
