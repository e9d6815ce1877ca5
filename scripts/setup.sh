#!/usr/bin/env bash
# One install path for `make setup`, CI and the Dockerfile. Idempotent: every step checks before it acts.
set -euo pipefail
VENV="${VENV:-.venv}"
PYTHON="${PYTHON:-python3.11}"
TORCH_VERSION="2.13.0"
MESA_MIN_MAJOR=25

log() { echo "[setup] $*"; }

as_root() { if [ "$(id -u)" = 0 ]; then "$@"; else sudo "$@"; fi; }

mesa_major() {
  dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null | sed -E 's/^([0-9]+:)?([0-9]+).*/\2/' || true
}

# Shared libraries the wheels load: Vulkan + Mesa (SAPIEN), libglib's libgthread (cv2, imported by mani_skill).
SYSTEM_PACKAGES="mesa-vulkan-drivers libvulkan1 libegl1 libgl1 libglib2.0-0"
REQUIRED_LIBS="libvulkan.so.1 libgthread-2.0.so.0"

missing_libs() {
  local lib; for lib in $REQUIRED_LIBS; do ldconfig -p | grep -q "$lib" || echo "$lib"; done
}

install_system_packages() {
  if [ "${SKIP_SYSTEM_PACKAGES:-0}" = 1 ]; then log "skipping system packages"; return; fi
  local have; have="$(mesa_major)"
  if [ -n "$have" ] && [ "$have" -ge "$MESA_MIN_MAJOR" ] && [ -z "$(missing_libs)" ]; then
    log "Vulkan loader, Mesa $have and libglib already present"; return
  fi
  if ! command -v apt-get >/dev/null; then
    echo "[setup] no apt-get: install $SYSTEM_PACKAGES (Mesa lavapipe >= $MESA_MIN_MAJOR) yourself" >&2; exit 1
  fi
  . /etc/os-release
  if [ "${VERSION_CODENAME:-}" = bookworm ]; then
    # Stock bookworm Mesa 22.3 lavapipe is rejected by SAPIEN 3 ("Failed to find a supported physical device").
    echo "deb http://deb.debian.org/debian bookworm-backports main" | as_root tee /etc/apt/sources.list.d/backports.list >/dev/null
    as_root apt-get update -qq
    # shellcheck disable=SC2086
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends -t bookworm-backports $SYSTEM_PACKAGES
  else
    as_root apt-get update -qq
    # shellcheck disable=SC2086
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $SYSTEM_PACKAGES
  fi
  have="$(mesa_major)"
  if [ -z "$have" ] || [ "$have" -lt "$MESA_MIN_MAJOR" ]; then
    echo "[setup] Mesa $have < $MESA_MIN_MAJOR after install; SAPIEN 3 cannot render on it" >&2; exit 1
  fi
  if [ -n "$(missing_libs)" ]; then echo "[setup] still missing after install: $(missing_libs)" >&2; exit 1; fi
  log "Mesa $have installed"
}

ensure_venv_module() {
  if "$PYTHON" -m venv --help >/dev/null 2>&1 && "$PYTHON" -c "import ensurepip" >/dev/null 2>&1; then return; fi
  [ "${SKIP_SYSTEM_PACKAGES:-0}" = 1 ] && { echo "[setup] $PYTHON lacks venv/ensurepip" >&2; exit 1; }
  as_root apt-get update -qq
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv python3-dev
}

# The torch wheel to install. On Linux PyPI's default torch wheel is the CUDA build (several GB of CUDA
# libraries), so Linux asks for the CPU build by its local version: from TORCH_INDEX_URL when given (the
# image: https://download.pytorch.org/whl/cpu), else from pip's configured sources (the dev machines have the
# CPU wheel in a local wheel folder). TORCH_CUDA=1 is the explicit way to take PyPI's CUDA build instead.
torch_requirement() {
  if [ "$(uname -s)" = Linux ] && [ "${TORCH_CUDA:-0}" != 1 ]; then echo "torch==$TORCH_VERSION+cpu"; else echo "torch==$TORCH_VERSION"; fi
}

install_torch() {
  local py="$1" want; want="$(torch_requirement)"
  local args=(-q install --no-deps "$want")
  if [ -n "${TORCH_INDEX_URL:-}" ]; then args+=(--index-url "$TORCH_INDEX_URL"); fi
  if ! "$py" -m pip "${args[@]}"; then
    echo "[setup] could not install $want${TORCH_INDEX_URL:+ from $TORCH_INDEX_URL}." >&2
    echo "[setup] set TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu for the CPU build, or TORCH_CUDA=1 for PyPI's CUDA build" >&2
    exit 1
  fi
}

install_python_packages() {
  ensure_venv_module
  if [ ! -x "$VENV/bin/python" ]; then log "creating $VENV"; "$PYTHON" -m venv "$VENV"; fi
  local py="$VENV/bin/python"
  local stamp="$VENV/.requirements.sha256"
  # RUNTIME_ONLY=1 (the image) leaves out requirements-dev.txt: tests, linters, unused declared dependencies.
  local files=(requirements.txt); [ "${RUNTIME_ONLY:-0}" = 1 ] || files+=(requirements-dev.txt)
  local want; want="$( (cat "${files[@]}"; torch_requirement) | sha256sum | cut -d' ' -f1)"
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then log "python packages up to date"; return; fi
  "$py" -m pip install -q --upgrade pip
  # torch first: nothing else may resolve it. Both files are complete pin lists (every dependency is listed),
  # installed with --no-deps so that packages a dependency declares but the kit never imports stay out.
  install_torch "$py"
  local f; for f in "${files[@]}"; do "$py" -m pip install -q --no-deps -r "$f"; done
  echo "$want" > "$stamp"
}

# The kit itself, editable (pyproject.toml: no dependencies of its own, all of them are pinned above). Skipped
# where there is no pyproject.toml yet: the image installs its dependencies before it copies the code.
install_kit() {
  [ -f pyproject.toml ] || { log "no pyproject.toml here: the kit itself is not installed"; return; }
  local py="$VENV/bin/python"
  if "$py" -c "import spec2021, sys; from pathlib import Path; sys.exit(Path(spec2021.__file__).parents[1] != Path.cwd())" 2>/dev/null \
     && [ "$VENV/.kit-installed" -nt pyproject.toml ]; then
    log "kit already installed from $(pwd)"; return
  fi
  "$py" -m pip install -q --no-deps --no-build-isolation -e .
  touch "$VENV/.kit-installed"
}

main() {
  cd "$(dirname "$0")/.."
  install_system_packages
  install_python_packages
  install_kit
  log "done"
}

# Sourced (as the tests do), it only defines the functions.
if [ "${BASH_SOURCE[0]}" = "$0" ]; then main; fi
