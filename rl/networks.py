"""Networks for TD3 and PPO. Every actor maps a *normalised* actor observation to an action in the
environment's units, so `actor(normalizer(obs))` is the deployed policy (rl/export.py)."""
import torch
from torch import nn


def mlp(in_dim: int, hidden: tuple[int, ...], out_dim: int, activation=nn.ReLU) -> nn.Sequential:
    layers: list[nn.Module] = []
    d = in_dim
    for h in hidden:
        layers += [nn.Linear(d, h), activation()]
        d = h
    layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


def _bounds(low, high, act_dim: int) -> tuple[torch.Tensor, torch.Tensor]:
    low = torch.as_tensor(low, dtype=torch.float32).reshape(act_dim)
    high = torch.as_tensor(high, dtype=torch.float32).reshape(act_dim)
    return low, high


class Actor(nn.Module):
    """Deterministic tanh-bounded actor (TD3). The last layer starts near zero, so the first action is
    the middle of the action box: for a residual policy with a symmetric box that is "no correction"."""

    def __init__(self, obs_dim: int, act_dim: int, low, high, hidden: tuple[int, ...] = (256, 256),
                 last_layer_scale: float = 1e-3):
        super().__init__()
        self.net = mlp(obs_dim, hidden, act_dim)
        last = self.net[-1]
        nn.init.uniform_(last.weight, -last_layer_scale, last_layer_scale)
        nn.init.zeros_(last.bias)
        low, high = _bounds(low, high, act_dim)
        self.register_buffer("action_scale", (high - low) / 2)
        self.register_buffer("action_bias", (high + low) / 2)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(obs)) * self.action_scale + self.action_bias


class TwinQ(nn.Module):
    """Two independent Q(s, a) heads for clipped double Q-learning; takes the critic observation."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...] = (256, 256)):
        super().__init__()
        self.q1 = mlp(obs_dim + act_dim, hidden, 1)
        self.q2 = mlp(obs_dim + act_dim, hidden, 1)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([obs, action], -1)
        return self.q1(x).squeeze(-1), self.q2(x).squeeze(-1)


class DistributionalTwinQ(nn.Module):
    """Two heads of categorical return distributions (C51, Bellemare et al. 2017; FastTD3's critic):
    each maps (critic obs, action) to `num_atoms` logits over the fixed, evenly spaced `support` of
    returns in [v_min, v_max]. `forward` gives the logits (for the cross-entropy loss), `q_values` the
    expected return of each head (what the actor maximises)."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...] = (256, 256),
                 num_atoms: int = 101, v_min: float = -250.0, v_max: float = 250.0):
        super().__init__()
        if num_atoms < 2 or not v_min < v_max:
            raise ValueError(f"need num_atoms >= 2 and v_min < v_max, got {num_atoms}, {v_min}, {v_max}")
        self.q1 = mlp(obs_dim + act_dim, hidden, num_atoms)
        self.q2 = mlp(obs_dim + act_dim, hidden, num_atoms)
        # a function of the config, not learned: kept out of the state dict
        self.register_buffer("support", torch.linspace(v_min, v_max, num_atoms), persistent=False)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([obs, action], -1)
        return self.q1(x), self.q2(x)

    def expected(self, logits: torch.Tensor) -> torch.Tensor:
        return logits.softmax(-1) @ self.support

    def q_values(self, obs: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        logits1, logits2 = self(obs, action)
        return self.expected(logits1), self.expected(logits2)


class GaussianActor(nn.Module):
    """PPO policy: Gaussian with a state-independent log std. `forward` is the deterministic (mean)
    action clipped to the box, which is what gets exported; `distribution` is used for training."""

    def __init__(self, obs_dim: int, act_dim: int, low, high, hidden: tuple[int, ...] = (64, 64),
                 init_log_std: float = 0.0, last_layer_scale: float = 0.01):
        super().__init__()
        self.mean_net = mlp(obs_dim, hidden, act_dim, activation=nn.Tanh)
        last = self.mean_net[-1]
        nn.init.orthogonal_(last.weight, last_layer_scale)
        nn.init.zeros_(last.bias)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(init_log_std)))
        low, high = _bounds(low, high, act_dim)
        self.register_buffer("low", low)
        self.register_buffer("high", high)
        self.register_buffer("action_scale", (high - low) / 2)
        self.register_buffer("action_bias", (high + low) / 2)

    def mean(self, obs: torch.Tensor) -> torch.Tensor:
        # the network works in [-1, 1] units; scale to the box so one std means the same for every joint
        return self.mean_net(obs) * self.action_scale + self.action_bias

    def distribution(self, obs: torch.Tensor) -> torch.distributions.Normal:
        std = self.log_std.exp() * self.action_scale
        return torch.distributions.Normal(self.mean(obs), std.expand(obs.shape[0], -1))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.clamp(self.mean(obs), self.low, self.high)


class ValueNet(nn.Module):
    """PPO critic V(s) on the critic observation."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...] = (64, 64)):
        super().__init__()
        self.net = mlp(obs_dim, hidden, 1, activation=nn.Tanh)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs).squeeze(-1)


class GaussianActorCritic(nn.Module):
    """The PPO pair in one module (asymmetric: actor and critic take their own observations)."""

    def __init__(self, actor_obs_dim: int, critic_obs_dim: int, act_dim: int, low, high,
                 hidden: tuple[int, ...] = (64, 64), init_log_std: float = 0.0):
        super().__init__()
        self.actor = GaussianActor(actor_obs_dim, act_dim, low, high, hidden, init_log_std)
        self.critic = ValueNet(critic_obs_dim, hidden)


class DeployedPolicy(nn.Module):
    """What runs on the robot: raw actor observation -> normaliser -> actor -> action in env units."""

    def __init__(self, normalizer: nn.Module, actor: nn.Module):
        super().__init__()
        self.normalizer = normalizer
        self.actor = actor

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.actor(self.normalizer(obs))
