#!/usr/bin/env bash
# One install path for `make setup`, CI and the Dockerfile. Idempotent: every step checks before it acts.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${VENV:-.venv}"
PYTHON="${PYTHON:-python3.11}"
TORCH_VERSION="2.13.0"
MESA_MIN_MAJOR=25

log() { echo "[setup] $*"; }

as_root() { if [ "$(id -u)" = 0 ]; then "$@"; else sudo "$@"; fi; }

mesa_major() {
  dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null | sed -E 's/^([0-9]+:)?([0-9]+).*/\2/' || true
}

install_system_packages() {
  if [ "${SKIP_SYSTEM_PACKAGES:-0}" = 1 ]; then log "skipping system packages"; return; fi
  local have; have="$(mesa_major)"
  if [ -n "$have" ] && [ "$have" -ge "$MESA_MIN_MAJOR" ] && ldconfig -p | grep -q libvulkan.so.1; then
    log "Vulkan loader and Mesa $have already present"; return
  fi
  if ! command -v apt-get >/dev/null; then
    echo "[setup] no apt-get: install the Vulkan loader and Mesa lavapipe >= $MESA_MIN_MAJOR yourself" >&2; exit 1
  fi
  . /etc/os-release
  if [ "${VERSION_CODENAME:-}" = bookworm ]; then
    # Stock bookworm Mesa 22.3 lavapipe is rejected by SAPIEN 3 ("Failed to find a supported physical device").
    echo "deb http://deb.debian.org/debian bookworm-backports main" | as_root tee /etc/apt/sources.list.d/backports.list >/dev/null
    as_root apt-get update -qq
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq -t bookworm-backports \
      mesa-vulkan-drivers libvulkan1 libegl1 libgl1
  else
    as_root apt-get update -qq
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq mesa-vulkan-drivers libvulkan1 libegl1 libgl1
  fi
  have="$(mesa_major)"
  if [ -z "$have" ] || [ "$have" -lt "$MESA_MIN_MAJOR" ]; then
    echo "[setup] Mesa $have < $MESA_MIN_MAJOR after install; SAPIEN 3 cannot render on it" >&2; exit 1
  fi
  log "Mesa $have installed"
}

ensure_venv_module() {
  if "$PYTHON" -m venv --help >/dev/null 2>&1 && "$PYTHON" -c "import ensurepip" >/dev/null 2>&1; then return; fi
  [ "${SKIP_SYSTEM_PACKAGES:-0}" = 1 ] && { echo "[setup] $PYTHON lacks venv/ensurepip" >&2; exit 1; }
  as_root apt-get update -qq
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv python3-dev
}

install_python_packages() {
  ensure_venv_module
  if [ ! -x "$VENV/bin/python" ]; then log "creating $VENV"; "$PYTHON" -m venv "$VENV"; fi
  local py="$VENV/bin/python"
  local stamp="$VENV/.requirements.sha256"
  local want; want="$(cat requirements.txt | sha256sum | cut -d' ' -f1)"
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then log "python packages up to date"; return; fi
  # torch first and pinned: otherwise a dependency resolves torch to a multi-GB CUDA build.
  "$py" -m pip install -q --upgrade pip
  # TORCH_INDEX_URL (e.g. https://download.pytorch.org/whl/cpu, the Docker default) picks the CPU wheel
  # where plain PyPI would serve the CUDA build; on the dev machines the CPU wheel is found locally.
  if [ -n "${TORCH_INDEX_URL:-}" ]; then
    "$py" -m pip install -q "torch==$TORCH_VERSION" --index-url "$TORCH_INDEX_URL"
  else
    "$py" -m pip install -q "torch==$TORCH_VERSION"
  fi
  "$py" -m pip install -q -r requirements.txt
  echo "$want" > "$stamp"
}

install_system_packages
install_python_packages
log "done"
