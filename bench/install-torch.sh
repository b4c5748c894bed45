#!/usr/bin/env bash
# Benchmark-only: PyTorch for Optuna's GPSampler, as the CPU wheel pinned here. Through uv or an
# unpinned requirement a multi-GB CUDA build would be pulled; the services never import torch.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install -q uv
python3 -m uv sync --group bench
python3 -m pip --python .venv/bin/python install -q torch==2.13.0
