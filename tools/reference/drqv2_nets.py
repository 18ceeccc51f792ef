"""DrQ-v2's encoder, actor and critic in PyTorch at any size, with the parameter names of its
checkpoints (convnet.0, trunk.1, policy.4, Q1.2, ...), the random shift with given integer offsets,
and one update whose every random draw is an argument. Written from drqv2.py's definitions, for
the agent's golden fixture (make_agent_golden.py) and its bench baseline (bench_agent_torch.py)."""

from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F


@dataclass
class Sizes:
    """Network sizes, as src/rl/networks.rs's NetworkConfig."""

    obs: tuple  # (channels, height, width) of a stacked observation
    action_dim: int
    conv_channels: int = 32
    feature_dim: int = 50
    hidden_dim: int = 1024

    def repr_dim(self):
        side = lambda s: (s - 3) // 2 + 1 - 6
        return self.conv_channels * side(self.obs[1]) * side(self.obs[2])


def mlp(widths):
    """Linear layers with ReLU between them, as torch.nn.Sequential (keys 0, 2, 4, ...)."""
    layers = []
    for i, (a, b) in enumerate(zip(widths, widths[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(widths) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def orthogonal_init(module):
    """DrQ-v2's weight init: orthogonal weights (gain sqrt(2) for convolutions), zero biases."""
    if isinstance(module, nn.Linear):
        nn.init.orthogonal_(module.weight.data)
        module.bias.data.fill_(0.0)
    elif isinstance(module, nn.Conv2d):
        nn.init.orthogonal_(module.weight.data, nn.init.calculate_gain("relu"))
        module.bias.data.fill_(0.0)


class Encoder(nn.Module):
    """obs / 255 - 0.5, a 3x3 stride-2 convolution and three stride-1 ones with ReLU, flattened."""

    def __init__(self, sizes):
        super().__init__()
        c = sizes.conv_channels
        self.convnet = nn.Sequential(
            nn.Conv2d(sizes.obs[0], c, 3, stride=2), nn.ReLU(),
            nn.Conv2d(c, c, 3), nn.ReLU(),
            nn.Conv2d(c, c, 3), nn.ReLU(),
            nn.Conv2d(c, c, 3), nn.ReLU())

    def forward(self, obs):
        return self.convnet(obs / 255.0 - 0.5).flatten(1)


def trunk(sizes):
    """Linear -> LayerNorm -> tanh."""
    return nn.Sequential(nn.Linear(sizes.repr_dim(), sizes.feature_dim), nn.LayerNorm(sizes.feature_dim), nn.Tanh())


class Actor(nn.Module):
    """The tanh mean action of the trunk's features."""

    def __init__(self, sizes):
        super().__init__()
        self.trunk = trunk(sizes)
        self.policy = mlp([sizes.feature_dim, sizes.hidden_dim, sizes.hidden_dim, sizes.action_dim])

    def forward(self, h):
        return torch.tanh(self.policy(self.trunk(h)))


class Critic(nn.Module):
    """Twin Q heads on [trunk(features), action]."""

    def __init__(self, sizes):
        super().__init__()
        widths = [sizes.feature_dim + sizes.action_dim, sizes.hidden_dim, sizes.hidden_dim, 1]
        self.trunk = trunk(sizes)
        self.Q1, self.Q2 = mlp(widths), mlp(widths)

    def forward(self, h, action):
        joined = torch.cat([self.trunk(h), action], dim=-1)
        return self.Q1(joined), self.Q2(joined)


def shift(x, offsets, pad=4):
    """The random shift of square images x [N, C, S, S] by integer offsets [N, 2] = (y, x) in
    [0, 2 pad]: replicate padding, then grid_sample at the base grid's pixel centres moved by the
    offsets (the grid's last axis is (x, y), hence the flip)."""
    n, _, h, w = x.shape
    assert h == w, "DrQ-v2's shift takes square images"
    padded = F.pad(x, (pad,) * 4, "replicate")
    step = 2.0 / (h + 2 * pad)
    centres = torch.linspace(-1.0 + step / 2, 1.0 - step / 2, h + 2 * pad, dtype=x.dtype, device=x.device)[:h]
    grid_x = centres.view(1, h).expand(h, h)
    base = torch.stack([grid_x, grid_x.t()], dim=-1).unsqueeze(0).expand(n, h, h, 2)
    moved = base + offsets.flip(-1).to(x.device, x.dtype).view(n, 1, 1, 2) * step
    return F.grid_sample(padded, moved, padding_mode="zeros", align_corners=False)


def random_offsets(n, pad=4):
    """Integer offsets [N, 2] drawn uniformly from [0, 2 pad], as RandomShiftsAug draws them."""
    return torch.randint(0, 2 * pad + 1, size=(n, 2))


def sample_action(mean, noise, std, clip):
    """TruncatedNormal.sample(clip): mean + clamp(std * noise, -clip, clip), clamped to
    (-1 + 1e-6, 1 - 1e-6) with the gradient passed straight through."""
    x = mean + torch.clamp(noise * std, -clip, clip)
    return x - x.detach() + torch.clamp(x, -1.0 + 1e-6, 1.0 - 1e-6).detach()


class Agent:
    """Encoder, actor, critic, target critic and their Adam optimisers, initialised on the CPU
    (so that a seed gives the same weights on any device) and then moved to `device`."""

    def __init__(self, sizes, lr=1e-4, tau=0.01, stddev_clip=0.3, pad=4, dtype=torch.float32, device="cpu"):
        self.encoder = Encoder(sizes).to(dtype)
        self.actor = Actor(sizes).to(dtype)
        self.critic = Critic(sizes).to(dtype)
        for net in (self.encoder, self.actor, self.critic):
            net.apply(orthogonal_init)
        self.target = Critic(sizes).to(dtype)
        self.target.load_state_dict(self.critic.state_dict())
        for net in (self.encoder, self.actor, self.critic, self.target):
            net.to(device)
        self.encoder_opt = torch.optim.Adam(self.encoder.parameters(), lr=lr)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=lr)
        self.tau, self.stddev_clip, self.pad = tau, stddev_clip, pad

    def update(self, batch, noise, std):
        """One update: the critic and encoder on the TD error, the actor on detached features,
        then the target critic. `batch` holds obs, action, reward, discount, next_obs; `noise`
        holds obs_shift, next_obs_shift, critic_noise, actor_noise. Returns the metrics."""
        features = self.encoder(shift(batch["obs"], noise["obs_shift"], self.pad))
        with torch.no_grad():
            next_features = self.encoder(shift(batch["next_obs"], noise["next_obs_shift"], self.pad))
            next_action = sample_action(self.actor(next_features), noise["critic_noise"], std, self.stddev_clip)
            t1, t2 = self.target(next_features, next_action)
            target_q = batch["reward"] + batch["discount"] * torch.min(t1, t2)
        q1, q2 = self.critic(features, batch["action"])
        critic_loss = F.mse_loss(q1, target_q) + F.mse_loss(q2, target_q)
        self.encoder_opt.zero_grad(set_to_none=True)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        self.encoder_opt.step()

        features = features.detach()
        action = sample_action(self.actor(features), noise["actor_noise"], std, self.stddev_clip)
        a1, a2 = self.critic(features, action)
        actor_loss = -torch.min(a1, a2).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()

        with torch.no_grad():
            for online, target in zip(self.critic.parameters(), self.target.parameters()):
                target.lerp_(online, self.tau)
        return {
            "critic_loss": critic_loss.item(),
            "critic_q1": q1.mean().item(),
            "critic_target_q": target_q.mean().item(),
            "actor_loss": actor_loss.item(),
        }

    def named_tensors(self):
        """Every parameter by our store keys: encoder.*, actor.*, critic.* and target.critic.*."""
        out = {}
        for prefix, net in [("encoder", self.encoder), ("actor", self.actor), ("critic", self.critic),
                            ("target.critic", self.target)]:
            for name, value in net.state_dict().items():
                out[f"{prefix}.{name}"] = value.detach().clone()
        return out
