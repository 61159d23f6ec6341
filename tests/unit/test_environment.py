"""The environment stays CPU-only: the machines this runs on have no GPU, and a CUDA build of
torch (or anything pulling NVIDIA's wheels) costs gigabytes for nothing."""

from __future__ import annotations

from importlib import metadata

import torch


def test_no_cuda_packages_are_installed() -> None:
    names = {(d.metadata["Name"] or "").lower() for d in metadata.distributions()}
    cuda = sorted(n for n in names if n.startswith(("nvidia-", "cuda-", "triton")))
    assert not cuda, f"CUDA packages in the environment: {cuda}"


def test_torch_is_the_cpu_build() -> None:
    assert torch.version.cuda is None and not torch.backends.cudnn.is_available()
