r"""The observation embedding of Appendix A.2.1 (Table 3, "Observation Embedding").

The tactile matrix (80 x 30) goes through a CNN (channels 4, 8, 16, 16; kernels 4, 4, 4, 2;
stride 2; ELU), which ends at 16 x 4 x 1 = 64 features; proprioception through an MLP (2 hidden
layers of 32, ELU) to 64 features. The two are summed element-wise into the 64-d embedding
:math:`o_t`. Decoders invert each: a ConvTranspose2d stack mirroring the CNN (kernels 2, 4, 4, 4)
and an MLP.

A body with several skin patches (``sticker_reach_infant``) observes one taxel grid per patch,
keyed by the patch's name (``tactile`` on the bodies with one). Each patch has its own CNN of
Table 3's layers, and the patches' embeddings are summed with the proprioception's, as the paper
sums its two modalities; each has its own decoder. (Same-shaped patches could share one
network, but the sum would then need a projection per patch to tell them apart, and the sharing
bought neither speed nor fit: ``docs/experiments.md``, "one network per patch".) The skin
travels as a mapping from patch name to taxels (a *skin*: ``{"tactile": (..., 80, 30)}`` on the
paper's body), and each patch's modules are named by their role and the patch's name after
``tactile`` (:func:`module_name`), so the one-patch bodies keep the networks, the initial
weights and the checkpoints they had.

Grids of other sizes than 80 x 30 are tiled (:func:`tiling`): each side is zero-padded (taxels
that never touch, at the far end) to the nearest size the stride-2 stack covers exactly, and the
decoder's image, of that size, is cut back or edge-padded to the patch's.

Proprioception enters the networks normalised to [-1, 1] by the joint ranges
(:func:`normalise_proprioception`): radians and metres differ by two orders of magnitude. This is
the one place the conversion is made.

Note:
    Table 3 lists decoder channels 16, 8, 4, 3; the last layer here has 1 channel (one tactile
    image). The mirrored stack yields 78 x 30, padded to 80 x 30 by repeating the end rows.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping

import torch
from torch import Tensor, nn

from selfprior_mj.config import EncoderConfig

__all__ = [
    "ConvTranspose2d",
    "Decoder",
    "Encoder",
    "Skin",
    "module_name",
    "normalise_proprioception",
    "tiling",
]

Skin = Mapping[str, Tensor]
"""One taxel grid ``(..., U, V)`` in [0, 1] per skin patch, keyed by the patch's observation
name (``tactile``, ``tactile_torso``, ...)."""

_STRIDE = 2


def normalise_proprioception(q: Tensor, low: Tensor, high: Tensor) -> Tensor:
    """Joint positions (rad, m) -> [-1, 1] by the joint ranges."""
    return 2.0 * (q - low) / (high - low) - 1.0


def module_name(role: str, patch: str) -> str:
    """A patch's module: its role followed by the patch's name after ``tactile``.

    >>> module_name("tactile_out", "tactile"), module_name("tactile_out", "tactile_torso")
    ('tactile_out', 'tactile_out_torso')
    """
    if not patch.startswith("tactile"):
        raise ValueError(f"a skin patch's observation is named tactile...; got {patch!r}")
    return role + patch.removeprefix("tactile")


def tiling(shape: tuple[int, int], kernels: tuple[int, ...]) -> tuple[int, int]:
    """The CNN's output cells ``(n_u, n_v)`` for a patch of ``shape`` taxels: per side the
    ``n >= 1`` whose exactly covered input, ``(n - 1) 2 + k`` taken back through the layers
    (the decoder's output from ``n`` cells), is nearest the side (the larger on a tie).

    >>> tiling((80, 30), (4, 4, 4, 2)), tiling((45, 15), (4, 4, 4, 2))
    ((4, 1), (2, 1))
    """

    def cells(side: int) -> int:
        n = 1
        while abs(_covered(n + 1, kernels) - side) <= abs(_covered(n, kernels) - side):
            n += 1
        return n

    return cells(shape[0]), cells(shape[1])


def _covered(cells: int, kernels: tuple[int, ...]) -> int:
    """The input side that ``cells`` output cells of the stride-2 stack cover exactly (and the
    side the mirrored deconvolutions make of them)."""
    for k in reversed(kernels):
        cells = (cells - 1) * _STRIDE + k
    return cells


def _patch_shapes(patches: Mapping[str, tuple[int, int]] | tuple[int, int]) -> dict:
    """``{name: (U, V)}``; a bare shape is the one patch ``tactile``."""
    if isinstance(patches, tuple):
        return {"tactile": patches}
    if not patches:
        raise ValueError("the encoder needs at least one skin patch")
    return {name: tuple(shape) for name, shape in patches.items()}


def _mlp(sizes: list[int], activation: type[nn.Module] = nn.ELU) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(itertools.pairwise(sizes)):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            layers.append(activation())
    return nn.Sequential(*layers)


class Encoder(nn.Module):
    """Observation -> 64-d embedding (a CNN per skin patch + proprioception MLP, summed).

    Arguments:
        config: Layer sizes.
        patches: Taxels ``(along, across)`` per patch name; a bare ``(along, across)`` is the
            one patch ``tactile``.
        n_joints: Size of proprioception.

    Example:
        >>> encoder = Encoder(EncoderConfig(), {"tactile": (80, 30)}, 3)
        >>> encoder({"tactile": torch.zeros(5, 80, 30)}, torch.zeros(5, 3)).shape
        torch.Size([5, 64])
    """

    def __init__(
        self,
        config: EncoderConfig,
        patches: Mapping[str, tuple[int, int]] | tuple[int, int],
        n_joints: int,
    ) -> None:
        super().__init__()
        self.patches = _patch_shapes(patches)
        self._padding: dict[str, tuple[int, int]] = {}
        for patch, shape in self.patches.items():
            layers: list[nn.Module] = []
            channels = (1, *config.channels)
            for c_in, c_out, k in zip(channels[:-1], channels[1:], config.kernels, strict=True):
                layers += [nn.Conv2d(c_in, c_out, k, stride=2), nn.ELU()]
            cnn = nn.Sequential(*layers, nn.Flatten())
            self.add_module(module_name("tactile", patch), cnn)
            cells = tiling(shape, config.kernels)
            self._padding[patch] = tuple(
                max(_covered(n, config.kernels) - side, 0)
                for n, side in zip(cells, shape, strict=True)
            )
            padded = (shape[0] + self._padding[patch][0], shape[1] + self._padding[patch][1])
            with torch.no_grad():
                flat = cnn(torch.zeros(1, 1, *padded)).shape[1]
            self.add_module(
                module_name("tactile_out", patch),
                nn.Identity() if flat == config.embedding else nn.Linear(flat, config.embedding),
            )
        self.proprioception = _mlp(
            [n_joints] + [config.mlp_hidden] * config.mlp_layers + [config.embedding]
        )
        self.size = config.embedding

    def embed_patch(self, patch: str, tactile: Tensor) -> Tensor:
        """One patch's CNN embedding: ``(..., U, V)`` -> ``(..., E)``."""
        batch = tactile.shape[:-2]
        image = tactile.reshape(-1, 1, *tactile.shape[-2:])
        pad_u, pad_v = self._padding[patch]
        if pad_u or pad_v:
            image = nn.functional.pad(image, (0, pad_v, 0, pad_u))
        cnn = getattr(self, module_name("tactile", patch))
        out = getattr(self, module_name("tactile_out", patch))
        return out(cnn(image)).reshape(*batch, self.size)

    def embed_touch(self, skin: Skin) -> Tensor:
        """The skin's embedding alone, the patches' CNN embeddings summed: ``(..., E)``."""
        missing = sorted(set(self.patches) - set(skin))
        if missing:
            raise KeyError(
                f"the skin lacks the patch(es) {missing}; the encoder has {list(self.patches)}"
            )
        embeddings = [self.embed_patch(patch, skin[patch]) for patch in self.patches]
        return embeddings[0] if len(embeddings) == 1 else torch.stack(embeddings).sum(0)

    def forward(self, skin: Skin, proprioception: Tensor) -> Tensor:
        """A skin (each patch ``(..., U, V)`` in [0, 1]) and normalised ``proprioception
        (..., n)`` -> ``(..., E)``."""
        return self.embed_touch(skin) + self.proprioception(proprioception)


class ConvTranspose2d(nn.ConvTranspose2d):
    r"""``nn.ConvTranspose2d`` (no padding, kernel a multiple of the stride), computed as a
    sub-pixel convolution: the same parameters, the same function, a faster kernel on CPU.

    With stride :math:`s` and kernel :math:`k = s t`, output row :math:`s m + r` gathers
    :math:`\sum_{a < t} x_{m-a} w_{r + s a}`, a :math:`t \times t` convolution of the input
    padded by :math:`t - 1` with :math:`s^2` output channels per channel, interleaved by
    ``pixel_shuffle``. PyTorch's own CPU kernel for transposed convolutions with few output
    channels is slow; this one is an ordinary convolution (``benchmarks/train_speed.py`` times
    the update).

    Example:
        >>> layer = ConvTranspose2d(4, 1, 4, stride=2)
        >>> x = torch.randn(3, 4, 38, 14)
        >>> reference = nn.functional.conv_transpose2d(x, layer.weight, layer.bias, stride=2)
        >>> bool(torch.allclose(layer(x), reference, atol=1e-5)), tuple(layer(x).shape)
        (True, (3, 1, 78, 30))
    """

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int, stride: int):
        super().__init__(in_channels, out_channels, kernel_size, stride=stride)
        if kernel_size % stride:
            raise ValueError(f"kernel {kernel_size} is not a multiple of the stride {stride}")

    def forward(self, x: Tensor) -> Tensor:
        s = self.stride[0]
        c_in, c_out, k, _ = self.weight.shape
        t = k // s
        # kernel[(o, r, c), i, p, q] = weight[i, o, r + s (t - 1 - p), c + s (t - 1 - q)]
        w = self.weight.reshape(c_in, c_out, t, s, t, s).flip(2, 4)
        kernel = w.permute(1, 3, 5, 0, 2, 4).reshape(c_out * s * s, c_in, t, t)
        y = nn.functional.conv2d(nn.functional.pad(x, (t - 1,) * 4), kernel)
        return nn.functional.pixel_shuffle(y, s) + self.bias[:, None, None]


class Decoder(nn.Module):
    """Embedding -> the means of the likelihood's Gaussians: a skin (one image per patch) and
    the proprioception.

    With ``config.tactile_given_pose`` each patch's image is decoded from the embedding and the
    decoded proprioception (its gradient stopped, so the tactile loss does not bend the pose's
    decoder): an MLP of the encoder's proprioception sizes maps the pose into the
    deconvolution's seed, where it is summed with the embedding's projection.

    Example:
        >>> config = EncoderConfig(tactile_given_pose=True)
        >>> skin, pose = Decoder(config, {"tactile": (80, 30)}, 3)(torch.zeros(5, 64))
        >>> skin["tactile"].shape, pose.shape
        (torch.Size([5, 80, 30]), torch.Size([5, 3]))
    """

    def __init__(
        self,
        config: EncoderConfig,
        patches: Mapping[str, tuple[int, int]] | tuple[int, int],
        n_joints: int,
    ) -> None:
        super().__init__()
        self.patches = _patch_shapes(patches)
        self._seeds: dict[str, tuple[int, int, int]] = {}
        # Mirror of the encoder: channels reversed, kernels reversed, stride 2.
        channels = (*reversed(config.channels), 1)
        kernels = tuple(reversed(config.kernels))
        for patch, shape in self.patches.items():
            self._seeds[patch] = (config.channels[-1], *tiling(shape, config.kernels))
            seed = self._seed_size(patch)
            self.add_module(module_name("tactile_in", patch), nn.Linear(config.embedding, seed))
            layers: list[nn.Module] = []
            for i, (c_in, c_out, k) in enumerate(
                zip(channels[:-1], channels[1:], kernels, strict=True)
            ):
                layers.append(ConvTranspose2d(c_in, c_out, k, stride=2))
                if i < len(kernels) - 1:
                    layers.append(nn.ELU())
            self.add_module(module_name("tactile", patch), nn.Sequential(*layers))
        self.proprioception = _mlp(
            [config.embedding] + [config.mlp_hidden] * config.mlp_layers + [n_joints]
        )
        for patch in self.patches:  # after the proprioception's, as on one patch
            self.add_module(
                module_name("pose_in", patch),
                _mlp(
                    [n_joints] + [config.mlp_hidden] * config.mlp_layers + [self._seed_size(patch)]
                )
                if config.tactile_given_pose
                else None,
            )

    def _seed_size(self, patch: str) -> int:
        c, u, v = self._seeds[patch]
        return c * u * v

    def decode_patch(self, patch: str, embedding: Tensor, proprioception: Tensor) -> Tensor:
        """One patch's image ``(..., U, V)`` from the embedding (and the decoded pose)."""
        batch = embedding.shape[:-1]
        x = getattr(self, module_name("tactile_in", patch))(embedding)
        pose_in = getattr(self, module_name("pose_in", patch))
        if pose_in is not None:
            x = x + pose_in(proprioception.detach())
        x = x.reshape(-1, *self._seeds[patch])
        image = getattr(self, module_name("tactile", patch))(x)[:, 0]
        along, across = self.patches[patch]
        pad_u, pad_v = along - image.shape[-2], across - image.shape[-1]
        if pad_u > 0 or pad_v > 0:
            pad_u, pad_v = max(pad_u, 0), max(pad_v, 0)
            image = nn.functional.pad(
                image[:, None],
                (pad_v // 2, pad_v - pad_v // 2, pad_u // 2, pad_u - pad_u // 2),
                mode="replicate",
            )[:, 0]
        image = image[..., :along, :across]
        return image.reshape(*batch, along, across)

    def forward(self, embedding: Tensor) -> tuple[dict[str, Tensor], Tensor]:
        """``(..., E)`` -> the decoded skin (each patch ``(..., U, V)``) and proprioception
        ``(..., n)``."""
        proprioception = self.proprioception(embedding)
        skin = {
            patch: self.decode_patch(patch, embedding, proprioception) for patch in self.patches
        }
        return skin, proprioception
