"""Shared test settings: headless plotting, no network logging, few threads."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("WANDB_MODE", "disabled")

import torch  # noqa: E402

torch.set_num_threads(1)  # tests are small; one thread avoids oversubscription on 2-core CI
