"""The VER PointNav policy (Wijmans et al. 2022) as a point-goal controller, in plain torch.

The network is habitat-baselines' ``PointNavResNetPolicy`` (``rl/ddppo/policy/resnet_policy.py``,
``resnet.py``, ``rl/models/rnn_state_encoder.py``, ``rl/ppo/policy.py``) rebuilt module by module
with the *same attribute names*, so its ``state_dict`` has exactly habitat-baselines' keys and
shapes and a habitat-baselines checkpoint loads without habitat installed. The configuration that
VLFM's ``pointnav_weights.pth`` uses (and ImagineNav's controller) is:

* inputs ``depth`` (224, 224, 1) in [0, 1] and ``pointgoal_with_gps_compass`` = (rho, theta),
  theta counter-clockwise positive, encoded as ``[rho, cos(-theta), sin(-theta)]`` -> ``tgt_embeding``
  (``Linear(3, 32)``; the misspelling is habitat-baselines');
* the previous action through ``prev_action_embedding`` (``Embedding(num_actions + 1, 32)``, index 0
  meaning "episode start");
* a ResNet-18 of habitat-baselines' own kind (GroupNorm, ``baseplanes=32``, ``ngroups=16``) on the
  2x average-pooled depth, a compression conv to 2048 features, ``visual_fc`` to 512;
* a 2-layer LSTM of 512 (``state_encoder.rnn``), a categorical head ``action_distribution.linear``
  over 4 actions (0 stop, 1 move_forward, 2 turn_left, 3 turn_right) and ``critic.fc``.

Checkpoints are read as habitat-baselines writes them (``{"state_dict": ..., "config": ...}``, keys
possibly prefixed ``actor_critic.``) or as a bare state dict. A checkpoint whose pickle holds
objects of packages that are not installed (habitat's ``omegaconf`` config) is read with an
unpickler that replaces those objects by inert placeholders: only torch tensors are kept, and no
code of the missing packages runs.
"""

from __future__ import annotations

import logging
import math
import pickle
import types
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from imaginenav.core.build import BuildContext, config_of
from imaginenav.core.errors import InputError
from imaginenav.core.geometry import RelativePose, compose, polar_from_relative, relative_pose_to_goal
from imaginenav.core.observations import agent_pose
from imaginenav.core.protocols import PointGoalController
from imaginenav.core.types import Action

logger = logging.getLogger(__name__)

__all__ = [
    "VERControllerConfig",
    "VERPointNavController",
    "PointNavResNetPolicy",
    "VERCheckpointError",
    "load_pointnav_state_dict",
    "policy_from_state_dict",
    "preprocess_depth",
]


class VERCheckpointError(InputError, RuntimeError):
    """A VER PointNav checkpoint that is missing or does not fit the network."""


# ---------------------------------------------------------------------------------------------
# The network, with habitat-baselines' module names.
# ---------------------------------------------------------------------------------------------
def _conv3x3(in_planes: int, out_planes: int, stride: int = 1) -> nn.Conv2d:
    return nn.Conv2d(in_planes, out_planes, kernel_size=3, stride=stride, padding=1, bias=False)


def _conv1x1(in_planes: int, out_planes: int, stride: int = 1) -> nn.Conv2d:
    return nn.Conv2d(in_planes, out_planes, kernel_size=1, stride=stride, bias=False)


class BasicBlock(nn.Module):
    """habitat-baselines' residual block: ``convs`` (conv, GN, ReLU, conv, GN) and ``downsample``."""

    expansion = 1

    def __init__(self, inplanes: int, planes: int, ngroups: int, stride: int = 1, downsample: nn.Module | None = None):
        super().__init__()
        self.convs = nn.Sequential(
            _conv3x3(inplanes, planes, stride),
            nn.GroupNorm(ngroups, planes),
            nn.ReLU(True),
            _conv3x3(planes, planes),
            nn.GroupNorm(ngroups, planes),
        )
        self.downsample = downsample
        self.relu = nn.ReLU(True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        residual = x if self.downsample is None else self.downsample(x)
        return self.relu(self.convs(x) + residual)


class ResNet(nn.Module):
    """habitat-baselines' ResNet (``conv1`` 7x7/2 + GN, 3x3/2 max-pool, four stages of blocks)."""

    def __init__(self, in_channels: int, base_planes: int, ngroups: int, layers: tuple[int, ...] = (2, 2, 2, 2)):
        super().__init__()
        self.conv1 = nn.Sequential(
            nn.Conv2d(in_channels, base_planes, kernel_size=7, stride=2, padding=3, bias=False),
            nn.GroupNorm(ngroups, base_planes),
            nn.ReLU(True),
        )
        self.maxpool = nn.MaxPool2d(kernel_size=3, stride=2, padding=1)
        self.inplanes = base_planes
        self.layer1 = self._make_layer(ngroups, base_planes, layers[0])
        self.layer2 = self._make_layer(ngroups, base_planes * 2, layers[1], stride=2)
        self.layer3 = self._make_layer(ngroups, base_planes * 4, layers[2], stride=2)
        self.layer4 = self._make_layer(ngroups, base_planes * 8, layers[3], stride=2)
        self.final_channels = self.inplanes
        self.final_spatial_compress = 1.0 / (2**5)

    def _make_layer(self, ngroups: int, planes: int, blocks: int, stride: int = 1) -> nn.Sequential:
        downsample = None
        if stride != 1 or self.inplanes != planes:
            downsample = nn.Sequential(_conv1x1(self.inplanes, planes, stride), nn.GroupNorm(ngroups, planes))
        layers = [BasicBlock(self.inplanes, planes, ngroups, stride, downsample)]
        self.inplanes = planes
        layers += [BasicBlock(self.inplanes, planes, ngroups) for _ in range(1, blocks)]
        return nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.maxpool(self.conv1(x))
        return self.layer4(self.layer3(self.layer2(self.layer1(x))))


class RunningMeanAndVar(nn.Module):
    """habitat-baselines' input normaliser (buffers ``_mean``, ``_var``, ``_count``); inference only."""

    def __init__(self, n_channels: int):
        super().__init__()
        self.register_buffer("_mean", torch.zeros(1, n_channels, 1, 1))
        self.register_buffer("_var", torch.zeros(1, n_channels, 1, 1))
        self.register_buffer("_count", torch.zeros(()))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        inv_stdev = torch.rsqrt(torch.clamp(self._var, min=1e-2))
        return (x - self._mean) * inv_stdev


class ResNetEncoder(nn.Module):
    """Depth encoder: 2x avg-pool, (normaliser), ResNet, compression conv to ~2048 features."""

    def __init__(
        self,
        input_hw: tuple[int, int] = (224, 224),
        in_channels: int = 1,
        baseplanes: int = 32,
        ngroups: int = 16,
        normalize_visual_inputs: bool = False,
    ):
        super().__init__()
        self.running_mean_and_var: nn.Module = RunningMeanAndVar(in_channels) if normalize_visual_inputs else nn.Sequential()
        self.backbone = ResNet(in_channels, baseplanes, ngroups)
        # habitat-baselines sizes the compression layer from the pooled input and the backbone's stride.
        final_h = int(math.ceil((input_hw[0] // 2) * self.backbone.final_spatial_compress))
        final_w = int(math.ceil((input_hw[1] // 2) * self.backbone.final_spatial_compress))
        num_compression_channels = int(round(2048 / (final_h * final_w)))
        self.compression = nn.Sequential(
            nn.Conv2d(self.backbone.final_channels, num_compression_channels, kernel_size=3, padding=1, bias=False),
            nn.GroupNorm(1, num_compression_channels),
            nn.ReLU(True),
        )
        self.output_shape = (num_compression_channels, final_h, final_w)

    def forward(self, depth_nhwc: torch.Tensor) -> torch.Tensor:
        # Contiguous NCHW: a permuted (channels-last) view sends CPU convolutions down a slow path.
        x = depth_nhwc.permute(0, 3, 1, 2).contiguous()
        x = F.avg_pool2d(x, 2)
        x = self.running_mean_and_var(x)
        return self.compression(self.backbone(x))


class LSTMStateEncoder(nn.Module):
    """``rnn`` = ``nn.LSTM``; the hidden state is habitat's ``(layers * 2, N, hidden)`` with h then c."""

    def __init__(self, input_size: int, hidden_size: int, num_layers: int = 2):
        super().__init__()
        self.num_recurrent_layers = num_layers * 2
        self.rnn = nn.LSTM(input_size=input_size, hidden_size=hidden_size, num_layers=num_layers)

    def forward(self, x: torch.Tensor, hidden: torch.Tensor, masks: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        hidden = torch.where(masks.view(1, -1, 1), hidden, hidden.new_zeros(()))
        h, c = torch.chunk(hidden.contiguous(), 2, 0)
        out, (h, c) = self.rnn(x.unsqueeze(0), (h.contiguous(), c.contiguous()))
        return out.squeeze(0), torch.cat([h, c], 0)


class GRUStateEncoder(nn.Module):
    """``rnn`` = ``nn.GRU``; hidden state ``(layers, N, hidden)``."""

    def __init__(self, input_size: int, hidden_size: int, num_layers: int = 1):
        super().__init__()
        self.num_recurrent_layers = num_layers
        self.rnn = nn.GRU(input_size=input_size, hidden_size=hidden_size, num_layers=num_layers)

    def forward(self, x: torch.Tensor, hidden: torch.Tensor, masks: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        hidden = torch.where(masks.view(1, -1, 1), hidden, hidden.new_zeros(()))
        out, hidden = self.rnn(x.unsqueeze(0), hidden.contiguous())
        return out.squeeze(0), hidden


class PointNavResNetNet(nn.Module):
    """Depth + point goal + previous action -> recurrent features (habitat-baselines' layout)."""

    def __init__(
        self,
        num_actions: int = 4,
        hidden_size: int = 512,
        num_recurrent_layers: int = 2,
        rnn_type: str = "LSTM",
        resnet_baseplanes: int = 32,
        input_hw: tuple[int, int] = (224, 224),
        in_channels: int = 1,
        normalize_visual_inputs: bool = False,
    ):
        super().__init__()
        self.prev_action_embedding = nn.Embedding(num_actions + 1, 32)
        self.tgt_embeding = nn.Linear(3, 32)
        self.visual_encoder = ResNetEncoder(
            input_hw, in_channels, resnet_baseplanes, resnet_baseplanes // 2, normalize_visual_inputs
        )
        self.visual_fc = nn.Sequential(
            nn.Flatten(), nn.Linear(int(np.prod(self.visual_encoder.output_shape)), hidden_size), nn.ReLU(True)
        )
        rnn_input = hidden_size + 32 + 32
        if rnn_type.lower() == "lstm":
            self.state_encoder: nn.Module = LSTMStateEncoder(rnn_input, hidden_size, num_recurrent_layers)
        elif rnn_type.lower() == "gru":
            self.state_encoder = GRUStateEncoder(rnn_input, hidden_size, num_recurrent_layers)
        else:
            raise ValueError(f"rnn_type must be 'LSTM' or 'GRU', got {rnn_type!r}")
        self.hidden_size = hidden_size

    @property
    def num_recurrent_layers(self) -> int:
        return self.state_encoder.num_recurrent_layers

    def forward(
        self,
        depth: torch.Tensor,
        pointgoal: torch.Tensor,
        hidden: torch.Tensor,
        prev_actions: torch.Tensor,
        masks: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        visual = self.visual_fc(self.visual_encoder(depth))
        goal = torch.stack([pointgoal[:, 0], torch.cos(-pointgoal[:, 1]), torch.sin(-pointgoal[:, 1])], -1)
        # Index 0 is the "start" token: the previous action does not count on an episode's first step.
        prev = self.prev_action_embedding(
            torch.where(masks.view(-1), prev_actions.view(-1) + 1, torch.zeros_like(prev_actions.view(-1)))
        )
        x = torch.cat([visual, self.tgt_embeding(goal), prev], dim=1)
        return self.state_encoder(x, hidden, masks)


class CategoricalNet(nn.Module):
    def __init__(self, num_inputs: int, num_outputs: int):
        super().__init__()
        self.linear = nn.Linear(num_inputs, num_outputs)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.linear(x)


class CriticHead(nn.Module):
    def __init__(self, input_size: int):
        super().__init__()
        self.fc = nn.Linear(input_size, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(x)


class PointNavResNetPolicy(nn.Module):
    """``net`` + ``action_distribution`` + ``critic``, as habitat-baselines' ``NetPolicy``."""

    def __init__(self, **net_kwargs: Any):
        super().__init__()
        self.net = PointNavResNetNet(**net_kwargs)
        num_actions = self.net.prev_action_embedding.num_embeddings - 1
        self.action_distribution = CategoricalNet(self.net.hidden_size, num_actions)
        self.critic = CriticHead(self.net.hidden_size)

    def initial_hidden(self, batch: int = 1, device: torch.device | str = "cpu") -> torch.Tensor:
        return torch.zeros(self.net.num_recurrent_layers, batch, self.net.hidden_size, device=device)

    def logits(
        self,
        depth: torch.Tensor,
        pointgoal: torch.Tensor,
        hidden: torch.Tensor,
        prev_actions: torch.Tensor,
        masks: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Action logits and the next hidden state (hidden: ``(layers, N, hidden)``)."""
        features, hidden = self.net(depth, pointgoal, hidden, prev_actions, masks)
        return self.action_distribution(features), hidden


# ---------------------------------------------------------------------------------------------
# Checkpoint reading.
# ---------------------------------------------------------------------------------------------
_SAFE_BUILTINS = {
    "set",
    "frozenset",
    "dict",
    "list",
    "tuple",
    "slice",
    "complex",
    "int",
    "float",
    "bool",
    "str",
    "bytes",
    "bytearray",
    "range",
    "object",
}


class _Placeholder:
    """Stands in for an object of a package that is not installed (its state is kept, inert)."""

    _qualname = "?"

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args, self.kwargs = args, kwargs

    def __setstate__(self, state: Any) -> None:
        self.state = state

    def __repr__(self) -> str:
        return f"<placeholder for {self._qualname}>"


class _TolerantUnpickler(pickle.Unpickler):
    """Resolves torch/numpy/collections globals; every other global becomes a ``_Placeholder``."""

    def find_class(self, module: str, name: str) -> Any:
        root = module.split(".")[0]
        if root in ("torch", "numpy", "collections", "_codecs", "copyreg"):
            return super().find_class(module, name)
        if module == "builtins" and name in _SAFE_BUILTINS:
            return super().find_class(module, name)
        return type(name, (_Placeholder,), {"_qualname": f"{module}.{name}"})


_tolerant_pickle = types.SimpleNamespace(Unpickler=_TolerantUnpickler, load=pickle.load, __name__="tolerant_pickle")


def _strip_prefixes(state: Mapping[str, Any]) -> OrderedDict[str, torch.Tensor]:
    out: OrderedDict[str, torch.Tensor] = OrderedDict()
    for key, value in state.items():
        if not isinstance(value, torch.Tensor):
            continue
        for prefix in ("module.", "actor_critic."):
            if key.startswith(prefix):
                key = key[len(prefix) :]
        out[key] = value
    return out


def load_pointnav_state_dict(path: str | Path) -> OrderedDict[str, torch.Tensor]:
    """The policy's tensors from a habitat-baselines checkpoint (or a bare state dict) at ``path``."""
    path = Path(path)
    if not path.is_file():
        raise VERCheckpointError(
            f"VER PointNav checkpoint not found: {path} (get VLFM's data/pointnav_weights.pth and pass its path)"
        )
    try:
        raw = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:
        # habitat-baselines pickles its omegaconf config next to the weights; read around it.
        logger.info("checkpoint %s holds non-tensor objects; reading it with placeholders for them", path)
        try:
            raw = torch.load(path, map_location="cpu", weights_only=False, pickle_module=_tolerant_pickle)
        except Exception as exc:  # noqa: BLE001 - any reader failure is one clear error here
            raise VERCheckpointError(f"cannot read VER PointNav checkpoint {path}: {exc}") from exc
    except Exception as exc:  # noqa: BLE001
        raise VERCheckpointError(f"cannot read VER PointNav checkpoint {path}: {exc}") from exc
    if isinstance(raw, Mapping) and isinstance(raw.get("state_dict"), Mapping):
        raw = raw["state_dict"]
    if not isinstance(raw, Mapping):
        raise VERCheckpointError(f"VER PointNav checkpoint {path} holds a {type(raw).__name__}, not a state dict")
    state = _strip_prefixes(raw)
    if not any(k.startswith("net.") for k in state):
        raise VERCheckpointError(f"VER PointNav checkpoint {path} has no 'net.*' tensors (not a PointNavResNetPolicy)")
    return state


def _infer_architecture(state: Mapping[str, torch.Tensor]) -> dict[str, Any]:
    """The constructor arguments that a habitat-baselines PointNavResNetPolicy state dict implies."""
    try:
        w_hh = state["net.state_encoder.rnn.weight_hh_l0"]
        conv1 = state["net.visual_encoder.backbone.conv1.0.weight"]
        n_embed = state["net.prev_action_embedding.weight"].shape[0]
    except KeyError as exc:
        raise VERCheckpointError(f"checkpoint lacks {exc.args[0]!r}: not a depth PointNavResNetPolicy") from exc
    hidden = int(w_hh.shape[1])
    gates = int(w_hh.shape[0]) // hidden
    rnn_type = {4: "LSTM", 3: "GRU"}.get(gates)
    if rnn_type is None:
        raise VERCheckpointError(f"recurrent weight shape {tuple(w_hh.shape)} is neither an LSTM nor a GRU")
    num_layers = sum(1 for k in state if k.startswith("net.state_encoder.rnn.weight_hh_l"))
    return {
        "num_actions": int(n_embed) - 1,
        "hidden_size": hidden,
        "num_recurrent_layers": num_layers,
        "rnn_type": rnn_type,
        "resnet_baseplanes": int(conv1.shape[0]),
        "in_channels": int(conv1.shape[1]),
        "normalize_visual_inputs": "net.visual_encoder.running_mean_and_var._mean" in state,
    }


def policy_from_state_dict(state: Mapping[str, torch.Tensor], input_hw: tuple[int, int] = (224, 224)) -> PointNavResNetPolicy:
    """Build the policy the state dict describes and load it (the critic may be absent)."""
    arch = _infer_architecture(state)
    if arch["in_channels"] != 1:
        raise VERCheckpointError(
            f"checkpoint's visual encoder takes {arch['in_channels']} channels; this controller feeds depth only (1)"
        )
    policy = PointNavResNetPolicy(input_hw=input_hw, **arch)
    expected = policy.state_dict()
    relevant = {k: v for k, v in state.items() if not k.startswith("aux_loss_modules.")}
    unexpected = sorted(set(relevant) - set(expected))
    missing = sorted(k for k in set(expected) - set(relevant) if not k.startswith("critic."))
    if unexpected or missing:
        raise VERCheckpointError(
            "checkpoint does not fit habitat-baselines' depth PointNavResNetPolicy (resnet18): "
            f"missing {missing[:5]}{'...' if len(missing) > 5 else ''}, "
            f"unexpected {unexpected[:5]}{'...' if len(unexpected) > 5 else ''}"
        )
    for key, value in relevant.items():
        if tuple(value.shape) != tuple(expected[key].shape):
            raise VERCheckpointError(
                f"checkpoint tensor {key!r} has shape {tuple(value.shape)}, the network expects {tuple(expected[key].shape)} "
                f"(input size {input_hw}?)"
            )
    policy.load_state_dict(relevant, strict=False)
    policy.eval()
    return policy


# ---------------------------------------------------------------------------------------------
# The controller.
# ---------------------------------------------------------------------------------------------
@dataclass
class VERControllerConfig:
    """Settings of the VER PointNav controller (defaults: VLFM's use of ``pointnav_weights.pth``)."""

    min_depth: float = 0.5
    """Depth sensor's near limit, metres: maps to 0 in the policy's input."""
    max_depth: float = 5.0
    """Depth sensor's far limit, metres: maps to 1 in the policy's input."""
    depth_is_normalized: bool = False
    """True when ``obs['depth']`` is already in [0, 1] (habitat's ``normalize_depth: True``)."""
    input_size: tuple[int, int] = (224, 224)
    """(height, width) the depth image is resized to (the policy was trained at 224x224)."""
    reach_radius: float = 0.3
    """The sub-goal counts as reached when the odometry distance to it is below this, metres."""
    max_steps: int = 100
    """Step budget per sub-goal; after it the controller gives up (returns None)."""
    stop_on_policy_stop: bool = True
    """Whether the policy's own STOP ends the sub-goal (else it is replaced by a turn)."""
    deterministic: bool = True
    """Take the most likely action (argmax); False samples from the policy's distribution."""
    depth_key: str = "depth"
    """Observation key of the depth image fed to the policy."""


def preprocess_depth(depth: np.ndarray, config: VERControllerConfig) -> torch.Tensor:
    """``(H, W[, 1])`` depth -> ``(1, h, w, 1)`` float tensor in [0, 1] at ``config.input_size``."""
    d = np.asarray(depth, dtype=np.float32)
    if d.ndim == 3:
        if d.shape[2] != 1:
            raise ValueError(f"depth must be (H, W) or (H, W, 1), got shape {d.shape}")
        d = d[:, :, 0]
    if d.ndim != 2:
        raise ValueError(f"depth must be (H, W) or (H, W, 1), got shape {d.shape}")
    if not config.depth_is_normalized:
        d = (d - config.min_depth) / (config.max_depth - config.min_depth)
    d = np.clip(np.nan_to_num(d, nan=1.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
    t = torch.from_numpy(np.ascontiguousarray(d))[None, None]
    if tuple(t.shape[2:]) != tuple(config.input_size):
        # VLFM resizes with area interpolation (cv2.INTER_AREA); torch's "area" is the same averaging.
        t = F.interpolate(t, size=tuple(config.input_size), mode="area")
    return t.permute(0, 2, 3, 1).contiguous()


def _odometry(obs: Mapping[str, Any]) -> RelativePose:
    if "gps" not in obs or "compass" not in obs:
        raise KeyError("the VER controller tracks its sub-goal by odometry: observations need 'gps' and 'compass'")
    return agent_pose(obs)


class VERPointNavController(PointGoalController):
    """PointGoalController driving a habitat-baselines VER PointNav policy on depth.

    ``reset(goal, obs)`` takes the sub-goal in the agent's frame and fixes it in the episode frame
    by odometry (gps/compass of ``obs``, or of the first observation ``act`` sees when ``obs`` is
    None); ``act(obs)`` returns the next action id, or None when the goal is within
    ``reach_radius``, the policy calls STOP, or the step budget is spent.
    """

    def __init__(self, checkpoint_path: str | Path, device: str = "cpu", config: VERControllerConfig | None = None):
        self.config = config or VERControllerConfig()
        self.device = torch.device(device)
        self.checkpoint_path = Path(checkpoint_path)
        state = load_pointnav_state_dict(checkpoint_path)
        self.policy = policy_from_state_dict(state, tuple(self.config.input_size)).to(self.device)
        self.num_actions = self.policy.action_distribution.linear.out_features
        self._goal_in_episode: RelativePose | None = None
        self._goal_in_agent: RelativePose | None = None
        self.status = "idle"
        """Why the last sub-goal ended: 'reached', 'policy_stop', 'budget', or 'running'/'idle'."""
        self._reset_recurrent()

    def _reset_recurrent(self) -> None:
        self._hidden = self.policy.initial_hidden(1, self.device)
        self._prev_action = torch.zeros(1, 1, dtype=torch.long, device=self.device)
        self._steps = 0

    def reset(self, goal: RelativePose, obs: Mapping[str, Any] | None = None) -> None:
        self._goal_in_agent = goal
        self._goal_in_episode = compose(_odometry(obs), goal) if obs is not None else None
        self._reset_recurrent()
        self.status = "running"

    def goal_in_agent_frame(self, obs: Mapping[str, Any]) -> RelativePose:
        """The sub-goal in the agent's current frame, by odometry."""
        if self._goal_in_agent is None:
            raise RuntimeError("VERPointNavController.act called before reset(goal)")
        if self._goal_in_episode is None:
            self._goal_in_episode = compose(_odometry(obs), self._goal_in_agent)
        return relative_pose_to_goal(_odometry(obs), self._goal_in_episode)

    def act(self, obs: Mapping[str, Any]) -> int | None:
        rel = self.goal_in_agent_frame(obs)
        rho, theta = polar_from_relative(rel)
        if rho < self.config.reach_radius:
            self.status = "reached"
            return None
        if self._steps >= self.config.max_steps:
            self.status = "budget"
            logger.info("VER controller gave up after %d steps, %.2f m from the sub-goal", self._steps, rho)
            return None
        if self.config.depth_key not in obs:
            raise KeyError(f"observation has no {self.config.depth_key!r} (the VER controller needs depth)")
        depth = preprocess_depth(obs[self.config.depth_key], self.config).to(self.device)
        pointgoal = torch.tensor([[rho, theta]], dtype=torch.float32, device=self.device)
        masks = torch.tensor([[self._steps > 0]], dtype=torch.bool, device=self.device)
        with torch.inference_mode():
            logits, self._hidden = self.policy.logits(depth, pointgoal, self._hidden, self._prev_action, masks)
            if self.config.deterministic:
                action = int(torch.argmax(logits, dim=-1).item())
            else:
                action = int(torch.distributions.Categorical(logits=logits).sample().item())
        self._steps += 1
        if action == Action.STOP:
            if self.config.stop_on_policy_stop:
                self.status = "policy_stop"
                return None
            # The policy thinks it has arrived but odometry disagrees: turn towards the goal instead.
            action = int(Action.TURN_LEFT if theta > 0 else Action.TURN_RIGHT)
        if not 0 < action < self.num_actions:
            raise VERCheckpointError(f"policy chose action {action}, outside its {self.num_actions} actions")
        # The policy is fed back the action actually executed, as in habitat-baselines' rollouts.
        self._prev_action = torch.tensor([[action]], dtype=torch.long, device=self.device)
        return int(Action(action))


# -- building from options (compose registry entry) --
def build_ver_controller(options: Mapping[str, Any], ctx: BuildContext) -> VERPointNavController:
    """The ``ver`` controller: ``checkpoint`` (required) and ``device``, the rest
    :class:`VERControllerConfig` fields (depth range by default the env's)."""
    options = dict(options)
    if "checkpoint" not in options:
        raise ValueError("the ver controller needs --controller-opt checkpoint=PATH (a habitat-baselines PointNav checkpoint)")
    checkpoint = options.pop("checkpoint")
    device = options.pop("device", "cpu")
    options.setdefault("min_depth", ctx.camera_spec.min_depth)
    options.setdefault("max_depth", ctx.camera_spec.max_depth)
    return VERPointNavController(checkpoint, device=device, config=config_of(VERControllerConfig, options))
