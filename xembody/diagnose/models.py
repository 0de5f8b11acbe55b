"""Behaviour-cloning policies (torch): a low-dimensional MLP and an image policy.

Both predict the scaled 7-D common action (optionally a chunk of ``k`` future actions, flattened
to ``7 * k``). Inputs are standardized with statistics stored in the model's buffers, so a saved
policy is self-contained.

The image policy sees the cameras and the arm's own state (TCP pose, gripper), not the objects'
poses: it has to find the objects in the pixels. Its encoder (one, shared by the cameras) is
``"conv"``, sized for a CPU (:class:`ConvEncoder`), or ``"resnet"``, a ResNet-18-style encoder
for a GPU (:class:`ImageEncoder`). With ``crop``, training sees random crops and evaluation the
centre crop (:func:`random_crops`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from xembody.errors import ConfigError

ACTION_DIM = 7


def _rot6(quat_xyzw: np.ndarray) -> np.ndarray:
    """First two columns of the rotation matrix ``(..., 6)``: continuous, and equal for q and -q."""
    x, y, z, w = (quat_xyzw[..., i] for i in range(4))
    c0 = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w)], axis=-1)
    c1 = np.stack([2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w)], axis=-1)
    return np.concatenate([c0, c1], axis=-1)


def policy_features(state: np.ndarray, object_state: np.ndarray) -> np.ndarray:
    """Policy input ``(T, 10 + 12 K)`` from ``state (T, 8)`` and ``object_state (T, 7 K)``.

    Quaternions become 6-D rotation features: the 1.x ``qw >= 0`` state quaternion flipped sign
    (``qx`` jumps between +1 and -1) right at the gripper-down pose every robot works in, which a
    network cannot learn across; the rotation matrix has no such jump. Each object contributes its
    position relative to the TCP, its position, and its rotation features.
    """
    state = np.asarray(state, dtype=np.float64)
    objects = np.asarray(object_state, dtype=np.float64)
    T = state.shape[0]
    tcp = state[:, :3]
    parts = [tcp, _rot6(state[:, 3:7]), state[:, 7:8]]
    for k in range(objects.shape[1] // 7):
        o = objects[:, 7 * k : 7 * k + 7]
        parts += [o[:, :3] - tcp, o[:, :3], _rot6(o[:, 3:7])]
    return np.concatenate(parts, axis=-1).reshape(T, -1).astype(np.float32)


#: which policy-feature columns ``with_history`` differences: all, or the gripper width alone
#: (column 9 of :func:`policy_features`: TCP 3, rotation 6, width 1, then the objects)
HISTORY_INPUTS: dict[str, slice] = {"all": slice(None), "gripper": slice(9, 10)}


def with_history(features: np.ndarray, history: int, inputs: str = "all") -> np.ndarray:
    """One episode's policy features ``(T, D)`` with ``history - 1`` earlier frames appended as
    differences ``x_t - x_{t-k}``, k = 1 .. history - 1 (before the first frame, the first frame),
    of the columns :data:`HISTORY_INPUTS` names. ``history=1`` returns ``features``: a memoryless
    policy."""
    if history < 1:
        raise ConfigError(f"history: expected >= 1 frames, found {history}")
    if inputs not in HISTORY_INPUTS:
        raise ConfigError(
            f"history inputs: expected one of {sorted(HISTORY_INPUTS)}, found {inputs!r}"
        )
    if history == 1:
        return features
    columns = features[:, HISTORY_INPUTS[inputs]]
    T = len(features)
    parts = [features]
    for k in range(1, history):
        parts.append(columns - columns[np.maximum(np.arange(T) - k, 0)])
    return np.concatenate(parts, axis=1)


#: image encoders: CPU-sized strided convolutions, or the ResNet-18-style one (a GPU's)
ENCODERS = ("conv", "resnet")


@dataclass(frozen=True)
class PolicySpec:
    """What a policy sees and predicts (``history``: frames of policy features, see
    :func:`with_history`; ``objects``: whether the features include the objects' poses)."""

    obs_dim: int
    chunk: int = 1
    history: int = 1
    history_inputs: str = "all"
    hidden: int = 256
    image: bool = False
    image_size: int = 64
    cameras: int = 1
    encoder: str = "conv"  # ENCODERS
    #: pixels cut off each side's total: training sees random (size - crop)^2 windows, evaluation
    #: the centre one (0: the whole image)
    crop: int = 0
    objects: bool = True

    def __post_init__(self) -> None:
        if self.encoder not in ENCODERS:
            raise ConfigError(f"encoder: expected one of {ENCODERS}, found {self.encoder!r}")
        if not 0 <= self.crop < self.image_size:
            raise ConfigError(
                f"crop: expected 0 <= crop < the image size {self.image_size}, found {self.crop}"
            )


class _Standardize(nn.Module):
    mean: torch.Tensor
    std: torch.Tensor

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    def fit(self, x: torch.Tensor) -> None:
        self.mean.copy_(x.mean(0))
        self.std.copy_(x.std(0).clamp_min(1e-3))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std


def _learnt_outputs(policy: nn.Module, spec: PolicySpec) -> None:
    """Give ``policy`` the buffer ``learnt`` ``(7 * chunk,)``: 1 for an output some training
    sample supervised, 0 for one that none did (a dimension every training episode's
    ``action_mask`` masks, such as SO-101's ``droll``). :func:`~xembody.diagnose.train.train_bc`
    sets it; the rollouts command zero motion where it is 0."""
    policy.register_buffer("learnt", torch.ones(ACTION_DIM * spec.chunk))


class LowDimPolicy(nn.Module):
    """A 2-hidden-layer MLP on ``state`` + ``object_state``: ``(B, obs_dim) -> (B, 7 * chunk)``."""

    def __init__(self, spec: PolicySpec) -> None:
        super().__init__()
        self.spec = spec
        self.norm = _Standardize(spec.obs_dim)
        _learnt_outputs(self, spec)
        self.net = nn.Sequential(
            nn.Linear(spec.obs_dim, spec.hidden),
            nn.ReLU(),
            nn.Linear(spec.hidden, spec.hidden),
            nn.ReLU(),
            nn.Linear(spec.hidden, ACTION_DIM * spec.chunk),
        )

    def forward(self, obs: torch.Tensor, images: torch.Tensor | None = None) -> torch.Tensor:
        return self.net(self.norm(obs))


class _BasicBlock(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.GroupNorm(8, cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.GroupNorm(8, cout)
        self.skip = (
            nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.GroupNorm(8, cout))
            if stride != 1 or cin != cout
            else nn.Identity()
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = torch.relu(self.bn1(self.conv1(x)))
        return torch.relu(self.bn2(self.conv2(y)) + self.skip(x))


class ImageEncoder(nn.Module):
    """A small ResNet-18-style encoder: ``(B, 3, H, W) uint8 -> (B, 128)`` with spatial softmax-free
    global average pooling. Four stages of basic blocks (32-64-96-128 channels)."""

    def __init__(self, out_dim: int = 128) -> None:
        super().__init__()
        widths = (32, 64, 96, out_dim)
        layers: list[nn.Module] = [nn.Conv2d(3, widths[0], 5, 2, 2, bias=False), nn.ReLU()]
        cin = widths[0]
        for k, w in enumerate(widths):
            layers += [_BasicBlock(cin, w, 1 if k == 0 else 2), _BasicBlock(w, w, 1)]
            cin = w
        self.body = nn.Sequential(*layers)
        self.out_dim = out_dim

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        x = images.float() / 255.0 - 0.5
        return self.body(x).mean(dim=(2, 3))


class SpatialSoftmax(nn.Module):
    """Each channel's expected image position under its softmax: ``(B, C, H, W) -> (B, 2 C)``
    (x then y, in [-1, 1]): where a feature is, not how strong it is."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, c, h, w = x.shape
        p = torch.softmax(x.flatten(2), dim=-1).view(b, c, h, w)
        xs = torch.linspace(-1.0, 1.0, w, device=x.device)
        ys = torch.linspace(-1.0, 1.0, h, device=x.device)
        return torch.cat([(p.sum(2) * xs).sum(-1), (p.sum(3) * ys).sum(-1)], dim=1)


class ConvEncoder(nn.Module):
    """A CPU-sized encoder: ``(B, 3, H, W) uint8 -> (B, 64)``. Four convolutions (16-32-32-32
    channels; 5x5 then 3x3, the first three of stride 2), ReLU between, then a spatial softmax:
    32 feature positions (x, y)."""

    def __init__(self) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.Conv2d(3, 16, 5, 2, 2),
            nn.ReLU(),
            nn.Conv2d(16, 32, 3, 2, 1),
            nn.ReLU(),
            nn.Conv2d(32, 32, 3, 2, 1),
            nn.ReLU(),
            nn.Conv2d(32, 32, 3, 1, 1),
            SpatialSoftmax(),
        )
        self.out_dim = 64

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.body(images.float() / 255.0 - 0.5)


def random_crops(images: np.ndarray, crop: int, rng: np.random.Generator) -> np.ndarray:
    """``(B, C, 3, S, S) -> (B, C, 3, S - crop, S - crop)``: each image its own random window
    (offsets drawn from ``rng``, rows then columns)."""
    b, c = images.shape[:2]
    size = images.shape[-1] - crop
    offsets = rng.integers(0, crop + 1, size=(b, c, 2))
    out = np.empty((*images.shape[:3], size, size), dtype=images.dtype)
    for i in range(b):
        for k in range(c):
            y, x = offsets[i, k]
            out[i, k] = images[i, k, :, y : y + size, x : x + size]
    return out


class ImagePolicy(nn.Module):
    """One image encoder for every camera (shared weights, one batched pass) + an MLP on the
    features and the state -> scaled action chunk."""

    def __init__(self, spec: PolicySpec) -> None:
        super().__init__()
        self.spec = spec
        self.encoder: ConvEncoder | ImageEncoder = (
            ConvEncoder() if spec.encoder == "conv" else ImageEncoder()
        )
        self.norm = _Standardize(spec.obs_dim)
        _learnt_outputs(self, spec)
        feat = self.encoder.out_dim * spec.cameras + spec.obs_dim
        self.head = nn.Sequential(
            nn.Linear(feat, spec.hidden),
            nn.ReLU(),
            nn.Linear(spec.hidden, spec.hidden),
            nn.ReLU(),
            nn.Linear(spec.hidden, ACTION_DIM * spec.chunk),
        )

    def forward(self, obs: torch.Tensor, images: torch.Tensor | None = None) -> torch.Tensor:
        if images is None:
            raise ConfigError("ImagePolicy needs images of shape (B, cameras, 3, H, W)")
        b, c = images.shape[:2]
        size = self.spec.image_size - self.spec.crop
        if images.shape[-1] > size:  # evaluation: the centre window of the training crops
            y = (images.shape[-2] - size) // 2
            x = (images.shape[-1] - size) // 2
            images = images[..., y : y + size, x : x + size]
        feats = self.encoder(images.flatten(0, 1)).view(b, c * self.encoder.out_dim)
        return self.head(torch.cat([feats, self.norm(obs)], dim=-1))


def make_policy(spec: PolicySpec) -> nn.Module:
    return ImagePolicy(spec) if spec.image else LowDimPolicy(spec)


__all__ = [
    "ACTION_DIM",
    "ENCODERS",
    "HISTORY_INPUTS",
    "ConvEncoder",
    "ImageEncoder",
    "ImagePolicy",
    "LowDimPolicy",
    "PolicySpec",
    "make_policy",
    "policy_features",
    "random_crops",
    "with_history",
]
