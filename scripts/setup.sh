#!/usr/bin/env bash
# Set up a fresh Debian machine: headless-rendering system packages, then a virtual
# environment in .venv with the pinned Python dependencies (CPU PyTorch) and this package.
set -euo pipefail
cd "$(dirname "$0")/.."

pkgs=(libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0)
missing=()
for p in "${pkgs[@]}"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
if [ ${#missing[@]} -gt 0 ]; then
  sudo_cmd=""
  [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq "${missing[@]}"
fi

python3 -m venv .venv
.venv/bin/pip install -q --upgrade pip
.venv/bin/pip install -q -c constraints.txt -e ".[dev,lerobot]"
MUJOCO_GL=egl .venv/bin/python -c "import newtonian_vae.envs as e; env = e.make('point_mass'); env.close()"
echo "set up: activate with '. .venv/bin/activate', then run 'nvae demo point_mass'"
