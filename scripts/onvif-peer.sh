#!/usr/bin/env bash
# Installs the virtual ONVIF camera the driver tests talk to (PyPI `ipycam`, pinned) into a venv
# outside the clone, and prints the venv's python. Quick when already installed. Tests find the
# python through $HYBRIDCAM_ONVIF_PYTHON (or the default venv path below).
set -euo pipefail
VENV="${HYBRIDCAM_ONVIF_VENV:-/var/cache/hybridcam-onvif-venv}"
IPYCAM_VERSION=1.3.0
if ! "$VENV/bin/python" -c "import ipycam, sys; sys.exit(ipycam.__version__ != '$IPYCAM_VERSION')" 2>/dev/null; then
  echo "installing ipycam $IPYCAM_VERSION into $VENV" >&2
  "$(command -v python3 || echo /usr/bin/python3)" -m venv "$VENV"
  "$VENV/bin/pip" install -q --disable-pip-version-check "ipycam==$IPYCAM_VERSION" >&2
fi
echo "$VENV/bin/python"
