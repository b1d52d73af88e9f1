#!/usr/bin/env bash
# Offscreen GL for MuJoCo: on a CPU-only Debian/Ubuntu machine install OSMesa (libosmesa6) if missing.
# GPU machines render with EGL through the NVIDIA driver and need nothing from here.
set -euo pipefail
if [ -e /dev/nvidia0 ] || [ -e /dev/nvidiactl ]; then
  exit 0
fi
if ldconfig -p 2>/dev/null | grep -q "libOSMesa.so"; then
  exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "warning: no libOSMesa and no apt-get: install OSMesa (or EGL/Mesa) for offscreen rendering" >&2
  exit 0
fi
SUDO=""
if [ "$(id -u)" != "0" ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
    echo "warning: libOSMesa missing; run 'apt-get install libosmesa6' as root for offscreen rendering" >&2
    exit 0
  fi
fi
echo "installing libosmesa6 for CPU offscreen rendering"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libosmesa6 >/dev/null
