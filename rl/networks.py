"""Networks for TD3 and PPO. Every actor maps a *normalised* actor observation to an action in the
environment's units, so `actor(normalizer(obs))` is the deployed policy (rl/export.py)."""
import torch
from torch import nn


ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}


def mlp(in_dim: int, hidden: tuple[int, ...], out_dim: int, activation=nn.ReLU,
        layer_norm: bool = False) -> nn.Sequential:
    """Linear layers with `activation` between them (a class, or a name of ACTIVATIONS); with
    `layer_norm`, a LayerNorm after each hidden Linear, before its activation."""
    if isinstance(activation, str):
        activation = ACTIVATIONS[activation]
    layers: list[nn.Module] = []
    d = in_dim
    for h in hidden:
        layers += [nn.Linear(d, h)] + ([nn.LayerNorm(h)] if layer_norm else []) + [activation()]
        d = h
    layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


def _bounds(low, high, act_dim: int) -> tuple[torch.Tensor, torch.Tensor]:
    low = torch.as_tensor(low, dtype=torch.float32).reshape(act_dim)
    high = torch.as_tensor(high, dtype=torch.float32).reshape(act_dim)
    return low, high


class Actor(nn.Module):
    """Deterministic tanh-bounded actor (TD3): gate * tanh(net(obs)), scaled to the action box.

    With `output_gate` (the default) the gate is a learned per-action scale that starts at 0, so
    the untrained actor gives the middle of the box for every observation: for a residual policy
    with a symmetric box that is "no correction", the base controller itself. The gate still
    learns (its gradient is dQ/da times tanh(net), which is not zero) and the network behind it
    too once the gate has moved. Adam moves the gate by at most about `lr` per actor update, so
    the policy's reach grows with training: an actor whose first few hundred updates climb a
    critic that has seen 1000 transitions (TD3's actor then runs into the box's corners: LittleDog's
    torque residual, mean |a| 0.83 after 250 updates, 0.999 after 436, falls in 0.3 s) stays within
    a few percent of its box. The gate is clamped to [-1, 1].

    Without it the last layer starts uniform in +-`last_layer_scale`, its bias at zero (at 0 both
    are exactly zero: the untrained output is the box's middle too, and it still learns, since
    the last layer's gradient is the hidden features times the output's and tanh'(0) = 1)."""

    def __init__(self, obs_dim: int, act_dim: int, low, high, hidden: tuple[int, ...] = (256, 256),
                 last_layer_scale: float = 1e-3, output_gate: bool = True):
        super().__init__()
        self.net = mlp(obs_dim, hidden, act_dim)
        last = self.net[-1]
        if output_gate:   # the layer keeps torch's init: tanh(net) must not be 0 for the gate to learn
            self.gate = nn.Parameter(torch.zeros(act_dim))
        else:
            nn.init.uniform_(last.weight, -last_layer_scale, last_layer_scale)
            self.gate = None
        nn.init.zeros_(last.bias)
        low, high = _bounds(low, high, act_dim)
        self.register_buffer("action_scale", (high - low) / 2)
        self.register_buffer("action_bias", (high + low) / 2)

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        # an actor saved without a gate acts as one whose gate is fully open
        if self.gate is not None and prefix + "gate" not in state_dict:
            state_dict[prefix + "gate"] = torch.ones_like(self.gate)
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        out = torch.tanh(self.net(obs))
        if self.gate is not None:
            out = out * self.gate.clamp(-1.0, 1.0)
        return out * self.action_scale + self.action_bias


class TwinQ(nn.Module):
    """Two independent Q(s, a) heads for clipped double Q-learning; takes the critic observation."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...] = (256, 256), layer_norm: bool = False):
        super().__init__()
        self.q1 = mlp(obs_dim + act_dim, hidden, 1, layer_norm=layer_norm)
        self.q2 = mlp(obs_dim + act_dim, hidden, 1, layer_norm=layer_norm)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([obs, action], -1)
        return self.q1(x).squeeze(-1), self.q2(x).squeeze(-1)


class DistributionalTwinQ(nn.Module):
    """Two heads of categorical return distributions (C51, Bellemare et al. 2017; FastTD3's critic):
    each maps (critic obs, action) to `num_atoms` logits over the fixed, evenly spaced `support` of
    returns in [v_min, v_max]. `forward` gives the logits (for the cross-entropy loss), `q_values` the
    expected return of each head (what the actor maximises)."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...] = (256, 256),
                 num_atoms: int = 101, v_min: float = -250.0, v_max: float = 250.0, layer_norm: bool = False):
        super().__init__()
        if num_atoms < 2 or not v_min < v_max:
            raise ValueError(f"need num_atoms >= 2 and v_min < v_max, got {num_atoms}, {v_min}, {v_max}")
        self.q1 = mlp(obs_dim + act_dim, hidden, num_atoms, layer_norm=layer_norm)
        self.q2 = mlp(obs_dim + act_dim, hidden, num_atoms, layer_norm=layer_norm)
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
    action clipped to the box, which is what gets exported; `distribution` is used for training.
    The mean's last layer starts orthogonal with gain `last_layer_scale`, its bias zero: at 0 (the
    default) the untrained mean is the middle of the box (a residual's "no correction") while the
    exploration std stays `init_log_std`'s."""

    def __init__(self, obs_dim: int, act_dim: int, low, high, hidden: tuple[int, ...] = (64, 64),
                 init_log_std: float = 0.0, last_layer_scale: float = 0.0, activation: str = "tanh"):
        super().__init__()
        self.mean_net = mlp(obs_dim, hidden, act_dim, activation=activation)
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

    def __init__(self, obs_dim: int, hidden: tuple[int, ...] = (64, 64), activation: str = "tanh"):
        super().__init__()
        self.net = mlp(obs_dim, hidden, 1, activation=activation)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs).squeeze(-1)


class GaussianActorCritic(nn.Module):
    """The PPO pair in one module (asymmetric: actor and critic take their own observations)."""

    def __init__(self, actor_obs_dim: int, critic_obs_dim: int, act_dim: int, low, high,
                 hidden: tuple[int, ...] = (64, 64), init_log_std: float = 0.0, activation: str = "tanh"):
        super().__init__()
        self.actor = GaussianActor(actor_obs_dim, act_dim, low, high, hidden, init_log_std, activation=activation)
        self.critic = ValueNet(critic_obs_dim, hidden, activation=activation)


class DeployedPolicy(nn.Module):
    """What runs on the robot: raw actor observation -> normaliser -> actor -> action in env units."""

    def __init__(self, normalizer: nn.Module, actor: nn.Module):
        super().__init__()
        self.normalizer = normalizer
        self.actor = actor

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.actor(self.normalizer(obs))
