#!/usr/bin/env bash
# Prepare, on a machine with the package index, what benchmarks/gpu_throughput.py needs on a lent
# GPU machine that has no index: the wheels its image lacks (MuJoCo, MuJoCo Warp, Warp,
# Gymnasium, SB3), for that machine's Python (3.12, x86-64), in folders that each fit one call.
#
# The device tool sends at most 64 MiB per call, and Warp's wheel alone is 150 MB, so it travels
# in pieces: .gpu/1 ... .gpu/N, one per call, each under 45 MiB; the last holds the other wheels
# too. On the device (see benchmarks/gpu_device.sh) each call stages its piece in /tmp/gpu-stage,
# and the last one puts Warp's wheel back together, installs, and runs.
#
#   bash benchmarks/gpu_wheels.sh          # writes .gpu/ (ignored by git)
set -euo pipefail
cd "$(dirname "$0")/.."
rm -rf .gpu && mkdir -p .gpu/wheels
platforms=()
for p in manylinux_2_35_x86_64 manylinux_2_34_x86_64 manylinux_2_28_x86_64 manylinux_2_27_x86_64 \
         manylinux_2_17_x86_64 manylinux2014_x86_64; do
  platforms+=(--platform "$p")
done
python3 -m pip download --quiet --no-deps --only-binary=:all: --python-version 3.12 \
  --implementation cp "${platforms[@]}" -d .gpu/wheels \
  warp-lang==1.20.1 mujoco-warp==4.2.0 mujoco==4.2.0 mujoco-core==4.2.0 mujoco-studio==4.2.0 \
  glfw pyopengl gymnasium==1.4.0 farama-notifications stable-baselines3==2.9.2 sb3-contrib==2.9.2
warp=$(ls .gpu/wheels/warp_lang-*.whl)
(cd .gpu && split -b 45M -d -a 1 "wheels/$(basename "$warp")" warp.part.)
rm "$warp"
n=0
for part in .gpu/warp.part.*; do
  n=$((n + 1))
  mkdir -p ".gpu/$n" && mv "$part" ".gpu/$n/"
done
mv .gpu/wheels/*.whl ".gpu/$n/"
basename "$warp" > ".gpu/$n/warp-wheel-name"
rmdir .gpu/wheels
du -sh .gpu/*
echo "$n calls: carry .gpu/1 ... .gpu/$n, one per call, in order (benchmarks/README.md#gpu-throughput)"
