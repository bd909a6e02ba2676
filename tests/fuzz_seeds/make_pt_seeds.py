"""Writes the PyTorch seeds of the checkpoint fuzz targets (tests/fuzz.rs): a tiny SCALE-style
checkpoint (`model_state` with float32, float64 and int64 tensors, as the official training script
saves it) and a latent-code file. Run with the network oracle venv:

    tests/oracle/.venv-torch/bin/python tests/fuzz_seeds/make_pt_seeds.py
"""
import os

import torch

here = os.path.dirname(os.path.abspath(__file__))
g = torch.Generator().manual_seed(7)
state = {
    "unet.conv1.weight": torch.randn(2, 3, 3, 3, generator=g),
    "unet.conv1.bias": torch.zeros(2, dtype=torch.float64),
    "unet.bn1.running_mean": torch.zeros(2),
    "unet.bn1.running_var": torch.ones(2),
    "unet.bn1.num_batches_tracked": torch.tensor(3, dtype=torch.int64),
    "decoder.conv1.weight": torch.randn(4, 2, 1, generator=g),
}
torch.save({"epoch": 1, "model_state": state}, os.path.join(here, "scale_tiny.pt"))
torch.save({"epoch": 1, "latent_codes": {"weight": torch.randn(1, 8, generator=g)}},
           os.path.join(here, "scale_latent_tiny.pt"))
