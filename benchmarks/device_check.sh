#!/usr/bin/env bash
# The CUDA checks, prepared as one device run (the device machine has torch, numpy, scipy, pytest
# and hypothesis, not mujoco, gymnasium or escnn; torchsym's core needs none of those):
#
#   device run:  bash benchmarks/device_check.sh        (timeout_s 480; about 5 minutes)
#
# 1. the CUDA tests: discovery on CUDA gives the CPU's group (tests/test_device.py) and an
#    EquivariantMLP on CUDA matches the CPU and stays equivariant (tests/test_nn_layers.py), and
#    so does the spectral form of EquivariantLinear (tests/test_nn_spectral.py);
# 2. benchmarks/discovery_speed.py --quick --device cuda: the paper-mode candidate test on CUDA
#    against the same process's paper loop and cKDTree (the figures issue 2 asks for on CUDA).
# Everything is written under $OUT (the device tool brings it back) and printed.
set -u -o pipefail
export PYTHONPATH="$PWD" PYTHONUNBUFFERED=1
OUT="${OUT:-/tmp/torchsym_device_check}"
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv 2>&1 | tee "$OUT/gpu.txt"
python3 -c "import torch; print('torch', torch.__version__, 'cuda', torch.cuda.is_available())" | tee -a "$OUT/gpu.txt"
python3 -m pytest -q -p no:cacheprovider tests/test_device.py tests/test_nn_layers.py tests/test_nn_spectral.py -k cuda -rs 2>&1 \
    | tee "$OUT/cuda_tests.txt"
tests=$?
timeout 360 python3 benchmarks/discovery_speed.py --quick --device cuda 2>&1 | tee "$OUT/discovery_speed_cuda.txt"
speed=$?
echo "exit: tests $tests, discovery_speed $speed" | tee "$OUT/exit.txt"
exit $(( tests != 0 ? tests : speed ))
