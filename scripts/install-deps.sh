#!/usr/bin/env bash
# Installs the system packages hybridcam needs (Debian 12). Quick and silent when all are present.
set -euo pipefail
PKGS=(libopencv-dev clang libclang-dev pkg-config ffmpeg python3 python3-venv)
if [[ "${HYBRIDCAM_BROWSER_TESTS:-1}" == "1" ]]; then
  PKGS+=(chromium chromium-driver)
fi
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "installing: ${missing[*]}" >&2
  SUDO=""
  [[ $(id -u) -ne 0 ]] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi
