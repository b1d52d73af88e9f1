"""R3M (Nair et al. 2022, facebookresearch/r3m): the released ResNet-18/34/50 visual representations.

The architecture is torchvision's ResNet (v1.5: the stride of a bottleneck sits in its 3x3 conv) written here
in plain torch with torchvision's module names, so the official state-dict keys load as they are; R3M replaces
``fc`` by an identity, so the embedding is the 512-d (18, 34) or 2048-d (50) average-pooled feature, not
normalised. Preprocessing follows R3M's ``forward``: inputs are 0-255 floats, divided by 255 inside the model;
a frame that is not 224 x 224 is resized (shorter side to 256, bilinear, antialiased: torchvision's tensor
``Resize``) and centre-cropped to 224 first; then ImageNet mean/std normalisation.

Checkpoint layout (R3M's ``load_r3m``): ``model.pt`` holds ``{"r3m": state_dict}`` of the model wrapped in
``torch.nn.DataParallel``, so every key starts with ``module.``; the visual keys are ``module.convnet.*``, and
the language heads (``module.lang_enc.*``, ``module.lang_rew.*``) are dropped, as ``remove_language_head``
does. The file is read with ``torch.load(weights_only=True)`` and checked strictly (missing, unexpected or
misshaped keys fail by name).

R3M-ViT: R3M's model code has a ViT-B/32 branch (``size=0``, from ``google/vit-base-patch32-224-in21k``),
but ``load_r3m`` offers only ``resnet18``, ``resnet34`` and ``resnet50``: no R3M ViT checkpoint is released,
so the MVR paper's "R3M-ViT" cannot be reproduced from public files and is not offered here.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path

import numpy as np
import torch
from torch import nn

from core.devices import select_device
from vlm.backbones.checkpoint import WeightsFileError, load_checked, read_state_dict
from vlm.backbones.preprocessing import IMAGENET_MEAN, IMAGENET_STD, center_crop, resize
from vlm.encoders.base import ImageEncoder, check_frames

R3M_SIZES = {18: ("basic", (2, 2, 2, 2)), 34: ("basic", (3, 4, 6, 3)), 50: ("bottleneck", (3, 4, 6, 3))}
"""ResNet depth -> (block type, blocks per stage), torchvision's."""
R3M_INPUT = 224
R3M_RESIZE = 256
LANGUAGE_HEADS = ("lang_enc", "lang_rew")
"""Keys R3M's ``remove_language_head`` drops (the language encoder and reward head, unused for vision)."""


def _conv3x3(cin: int, cout: int, stride: int = 1) -> nn.Conv2d:
    return nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False)


def _conv1x1(cin: int, cout: int, stride: int = 1) -> nn.Conv2d:
    return nn.Conv2d(cin, cout, 1, stride=stride, bias=False)


class BasicBlock(nn.Module):
    """torchvision's ResNet basic block (two 3x3 convs)."""

    expansion = 1

    def __init__(self, cin: int, planes: int, stride: int = 1, downsample: nn.Module | None = None) -> None:
        super().__init__()
        self.conv1, self.bn1 = _conv3x3(cin, planes, stride), nn.BatchNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.conv2, self.bn2 = _conv3x3(planes, planes), nn.BatchNorm2d(planes)
        self.downsample = downsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + (x if self.downsample is None else self.downsample(x)))


class Bottleneck(nn.Module):
    """torchvision's ResNet v1.5 bottleneck (1x1, strided 3x3, 1x1 with 4x expansion)."""

    expansion = 4

    def __init__(self, cin: int, planes: int, stride: int = 1, downsample: nn.Module | None = None) -> None:
        super().__init__()
        self.conv1, self.bn1 = _conv1x1(cin, planes), nn.BatchNorm2d(planes)
        self.conv2, self.bn2 = _conv3x3(planes, planes, stride), nn.BatchNorm2d(planes)
        self.conv3, self.bn3 = _conv1x1(planes, planes * 4), nn.BatchNorm2d(planes * 4)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = downsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.relu(self.bn2(self.conv2(out)))
        out = self.bn3(self.conv3(out))
        return self.relu(out + (x if self.downsample is None else self.downsample(x)))


class ResNet(nn.Module):
    """torchvision's ResNet with its module names; ``fc`` is R3M's identity, so the output is the pooled feature."""

    def __init__(self, block: type[BasicBlock] | type[Bottleneck], layers: tuple[int, ...]) -> None:
        super().__init__()
        self.inplanes = 64
        self.conv1 = nn.Conv2d(3, 64, kernel_size=7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(kernel_size=3, stride=2, padding=1)
        self.layer1 = self._make_layer(block, 64, layers[0])
        self.layer2 = self._make_layer(block, 128, layers[1], stride=2)
        self.layer3 = self._make_layer(block, 256, layers[2], stride=2)
        self.layer4 = self._make_layer(block, 512, layers[3], stride=2)
        self.avgpool = nn.AdaptiveAvgPool2d((1, 1))
        self.fc: nn.Module = nn.Identity()
        self.out_dim = 512 * block.expansion
        for m in self.modules():  # torchvision's initialisation (only random-weight runs see it)
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)

    def _make_layer(self, block: type[BasicBlock] | type[Bottleneck], planes: int, blocks: int,
                    stride: int = 1) -> nn.Sequential:
        downsample = None
        if stride != 1 or self.inplanes != planes * block.expansion:
            downsample = nn.Sequential(_conv1x1(self.inplanes, planes * block.expansion, stride),
                                       nn.BatchNorm2d(planes * block.expansion))
        layers: list[nn.Module] = [block(self.inplanes, planes, stride, downsample)]
        self.inplanes = planes * block.expansion
        layers += [block(self.inplanes, planes) for _ in range(1, blocks)]
        return nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        x = self.layer4(self.layer3(self.layer2(self.layer1(x))))
        return self.fc(torch.flatten(self.avgpool(x), 1))


def resnet(depth: int) -> ResNet:
    """ResNet-18, -34 or -50 in torchvision's layout."""
    if depth not in R3M_SIZES:
        raise ValueError(f"R3M ResNet depth must be one of {', '.join(map(str, R3M_SIZES))}, got {depth}")
    kind, layers = R3M_SIZES[depth]
    return ResNet(BasicBlock if kind == "basic" else Bottleneck, layers)


class R3M(nn.Module):
    """R3M's visual model: ``convnet`` (a ResNet, fc = identity) behind R3M's own preprocessing."""

    mean: torch.Tensor  # buffers (register_buffer)
    std: torch.Tensor

    def __init__(self, depth: int = 50) -> None:
        super().__init__()
        self.depth = depth
        self.convnet = resnet(depth)
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    @property
    def out_dim(self) -> int:
        return self.convnet.out_dim

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """float[B, 3, H, W] in 0-255 -> [B, out_dim] (R3M's ``forward``: resize/crop unless 224 x 224, /255, norm)."""
        x = obs.float() / 255.0
        if tuple(x.shape[-2:]) != (R3M_INPUT, R3M_INPUT):
            h, w = x.shape[-2:]
            short, long = min(h, w), max(h, w)
            long_new = int(R3M_RESIZE * long / short)
            x = resize(x, (R3M_RESIZE, long_new) if h <= w else (long_new, R3M_RESIZE))
            x = center_crop(x, (R3M_INPUT, R3M_INPUT))
        return self.convnet((x - self.mean) / self.std)


def r3m_state_dict(path: str | Path, name: str) -> dict[str, torch.Tensor]:
    """The visual tensors of an official R3M ``model.pt``: ``["r3m"]``, ``module.`` stripped, language heads dropped."""
    state = read_state_dict(path, name)  # unwraps {"r3m": ...} and strips DataParallel's "module." prefix
    state = {k: v for k, v in state.items() if not any(h in k for h in LANGUAGE_HEADS)}
    if not state:
        raise WeightsFileError(str(path), "it holds no visual weights (only R3M's language heads?)", name)
    return state


class R3MEncoder(ImageEncoder):
    """A frozen R3M model as an `ImageEncoder` (eval mode, inference mode, fp16 autocast on CUDA)."""

    def __init__(self, name: str, model: R3M, *, device: str = "cpu", weights: str = "random") -> None:
        self.name, self.weights = name, weights
        self.device = select_device(device)
        self.model = model.to(self.device).train(False).requires_grad_(False)
        self.embed_dim, self.image_size = model.out_dim, R3M_INPUT
        self.description = f"R3M ResNet-{model.depth} (Ego4D), {self.embed_dim}-d" + (
            " [RANDOM WEIGHTS]" if weights == "random" else "")

    def encode(self, frames: np.ndarray) -> np.ndarray:
        check_frames(frames)
        with torch.inference_mode(), _autocast(self.device):
            x = torch.from_numpy(np.ascontiguousarray(frames)).to(self.device).permute(0, 3, 1, 2)
            return self.model(x).float().cpu().numpy()


def _autocast(device: torch.device) -> AbstractContextManager[object]:
    return torch.autocast("cuda", dtype=torch.float16) if device.type == "cuda" else nullcontext()


def make_r3m(depth: int) -> Callable[..., R3MEncoder]:
    """The factory of ``r3m-<depth>``: weights resolved like every backbone's (path, env var, cache)."""

    def factory(*, device: str = "cpu", weights: str | None = None, random_weights: bool = False) -> R3MEncoder:
        from vlm.backbones.weights import resolve_backbone_weights

        name = f"r3m-{depth}"
        path = None if random_weights else resolve_backbone_weights(name, weights)
        state = r3m_state_dict(path, name) if path is not None else None  # a bad file fails before the build
        model = R3M(depth)
        if state is not None:
            load_checked(model, state, str(path), optional=("*.num_batches_tracked",), name=name)
        return R3MEncoder(name, model, device=device, weights=str(path) if path is not None else "random")

    return factory
