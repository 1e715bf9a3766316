#!/usr/bin/env bash
# The CUDA checks, prepared as one device run (the device machine has torch, numpy, scipy, pytest
# and hypothesis, not mujoco, gymnasium or escnn; torchsym's core needs none of those):
#
#   device run:  bash benchmarks/device_check.sh        (timeout_s 560; about 8 minutes)
#
# 1. the CUDA tests: discovery on CUDA gives the CPU's group (tests/test_device.py) and an
#    EquivariantMLP on CUDA matches the CPU and stays equivariant (tests/test_nn_layers.py), and
#    so does the spectral form of EquivariantLinear (tests/test_nn_spectral.py);
# 2. benchmarks/discovery_speed.py --quick --device cuda: the paper-mode candidate test on CUDA
#    against the same process's paper loop and cKDTree (the figures issue 2 asks for on CUDA);
# 3. benchmarks/large_buffers.py --sizes 1e5,1e6 on cuda, then on the same machine's CPU: the
#    calibrated discover's first call in a fresh process and its working-set check.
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
large=0
for dev in cuda cpu; do
    timeout 150 python3 benchmarks/large_buffers.py --sizes 1e5,1e6 --repeats 1 --check-seeds 1 --device $dev 2>&1 \
        | tee "$OUT/large_buffers_$dev.txt" || large=$?
done
echo "exit: tests $tests, discovery_speed $speed, large_buffers $large" | tee "$OUT/exit.txt"
exit $(( tests != 0 ? tests : speed != 0 ? speed : large ))
