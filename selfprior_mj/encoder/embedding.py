r"""The observation embedding of Appendix A.2.1 (Table 3, "Observation Embedding").

The tactile matrix (80 x 30) goes through a CNN (channels 4, 8, 16, 16; kernels 4, 4, 4, 2;
stride 2; ELU), which ends at 16 x 4 x 1 = 64 features; proprioception through an MLP (2 hidden
layers of 32, ELU) to 64 features. The two are summed element-wise into the 64-d embedding
:math:`o_t`. Decoders invert each: a ConvTranspose2d stack mirroring the CNN (kernels 2, 4, 4, 4)
and an MLP.

Proprioception enters the networks normalised to [-1, 1] by the joint ranges
(:func:`normalise_proprioception`): radians and metres differ by two orders of magnitude. This is
the one place the conversion is made.

Note:
    Table 3 lists decoder channels 16, 8, 4, 3; the last layer here has 1 channel (one tactile
    image). The mirrored stack yields 78 x 30, padded to 80 x 30 by repeating the end rows.
"""

from __future__ import annotations

import itertools

import torch
from torch import Tensor, nn

from selfprior_mj.config import EncoderConfig

__all__ = ["ConvTranspose2d", "Decoder", "Encoder", "normalise_proprioception"]


def normalise_proprioception(q: Tensor, low: Tensor, high: Tensor) -> Tensor:
    """Joint positions (rad, m) -> [-1, 1] by the joint ranges."""
    return 2.0 * (q - low) / (high - low) - 1.0


def _mlp(sizes: list[int], activation: type[nn.Module] = nn.ELU) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(itertools.pairwise(sizes)):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            layers.append(activation())
    return nn.Sequential(*layers)


class Encoder(nn.Module):
    """Observation -> 64-d embedding (tactile CNN + proprioception MLP, summed).

    Arguments:
        config: Layer sizes.
        tactile_shape: Taxels ``(along, across)``.
        n_joints: Size of proprioception.

    Example:
        >>> encoder = Encoder(EncoderConfig(), (80, 30), 3)
        >>> encoder(torch.zeros(5, 80, 30), torch.zeros(5, 3)).shape
        torch.Size([5, 64])
    """

    def __init__(
        self, config: EncoderConfig, tactile_shape: tuple[int, int], n_joints: int
    ) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        channels = (1, *config.channels)
        for c_in, c_out, k in zip(channels[:-1], channels[1:], config.kernels, strict=True):
            layers += [nn.Conv2d(c_in, c_out, k, stride=2), nn.ELU()]
        self.tactile = nn.Sequential(*layers, nn.Flatten())
        with torch.no_grad():
            flat = self.tactile(torch.zeros(1, 1, *tactile_shape)).shape[1]
        self.tactile_out = (
            nn.Identity() if flat == config.embedding else nn.Linear(flat, config.embedding)
        )
        self.proprioception = _mlp(
            [n_joints] + [config.mlp_hidden] * config.mlp_layers + [config.embedding]
        )
        self.size = config.embedding

    def embed_touch(self, tactile: Tensor) -> Tensor:
        """The tactile CNN's embedding alone: ``(..., U, V)`` -> ``(..., E)``."""
        batch = tactile.shape[:-2]
        image = tactile.reshape(-1, 1, *tactile.shape[-2:])
        return self.tactile_out(self.tactile(image)).reshape(*batch, self.size)

    def forward(self, tactile: Tensor, proprioception: Tensor) -> Tensor:
        """``tactile (..., U, V)`` in [0, 1], normalised ``proprioception (..., n)`` -> ``(..., E)``."""
        return self.embed_touch(tactile) + self.proprioception(proprioception)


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
    """Embedding -> tactile image (logits-free mean in [0, 1] via sigmoid) and proprioception.

    With ``config.tactile_given_pose`` the tactile image is decoded from the embedding and the
    decoded proprioception (its gradient stopped, so the tactile loss does not bend the pose's
    decoder): an MLP of the encoder's proprioception sizes maps the pose into the
    deconvolution's seed, where it is summed with the embedding's projection.

    Example:
        >>> config = EncoderConfig(tactile_given_pose=True)
        >>> tactile, pose = Decoder(config, (80, 30), 3)(torch.zeros(5, 64))
        >>> tactile.shape, pose.shape
        (torch.Size([5, 80, 30]), torch.Size([5, 3]))
    """

    def __init__(
        self, config: EncoderConfig, tactile_shape: tuple[int, int], n_joints: int
    ) -> None:
        super().__init__()
        self.tactile_shape = tactile_shape
        # Mirror of the encoder: channels reversed, kernels reversed, stride 2.
        self.seed_shape = (config.channels[-1], 4, 1)
        seed = config.channels[-1] * 4 * 1
        self.tactile_in = nn.Linear(config.embedding, seed)
        layers: list[nn.Module] = []
        channels = (*reversed(config.channels), 1)
        kernels = tuple(reversed(config.kernels))
        for i, (c_in, c_out, k) in enumerate(
            zip(channels[:-1], channels[1:], kernels, strict=True)
        ):
            layers.append(ConvTranspose2d(c_in, c_out, k, stride=2))
            if i < len(kernels) - 1:
                layers.append(nn.ELU())
        self.tactile = nn.Sequential(*layers)
        self.proprioception = _mlp(
            [config.embedding] + [config.mlp_hidden] * config.mlp_layers + [n_joints]
        )
        self.pose_in = (
            _mlp([n_joints] + [config.mlp_hidden] * config.mlp_layers + [seed])
            if config.tactile_given_pose
            else None
        )

    def forward(self, embedding: Tensor) -> tuple[Tensor, Tensor]:
        """``(..., E)`` -> tactile logits ``(..., U, V)`` and proprioception ``(..., n)``."""
        batch = embedding.shape[:-1]
        proprioception = self.proprioception(embedding)
        x = self.tactile_in(embedding)
        if self.pose_in is not None:
            x = x + self.pose_in(proprioception.detach())
        x = x.reshape(-1, *self.seed_shape)
        image = self.tactile(x)[:, 0]
        along, across = self.tactile_shape
        pad_u, pad_v = along - image.shape[-2], across - image.shape[-1]
        if pad_u or pad_v:
            image = nn.functional.pad(
                image[:, None],
                (pad_v // 2, pad_v - pad_v // 2, pad_u // 2, pad_u - pad_u // 2),
                mode="replicate",
            )[:, 0]
        image = image[..., :along, :across]
        return image.reshape(*batch, along, across), proprioception
