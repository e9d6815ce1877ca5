# The evaluator image: Debian 12 + Python 3.11, installed by the same scripts/setup.sh as `make setup`.
#
#   docker build -t ms2021-eval .                          # CPU hosts: renders with Mesa lavapipe
#   docker build -t ms2021-eval:gpu --build-arg RENDER=gpu . # GPU hosts: NVIDIA Vulkan ICD registered
#   docker run --rm ms2021-eval --env OpenCabinetDrawer-v0 --level-range 100-110
#   docker run --rm --gpus all -e NVIDIA_DRIVER_CAPABILITIES=all ms2021-eval:gpu --env PushChair-v0
FROM python:3.11-slim-bookworm

ARG RENDER=cpu
# torch must be the CPU build (PyPI's default Linux wheel pulls several GB of CUDA libraries)
ARG TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu
ENV DEBIAN_FRONTEND=noninteractive \
    PYTHONUNBUFFERED=1 \
    XDG_RUNTIME_DIR=/tmp/xdg-runtime \
    NVIDIA_DRIVER_CAPABILITIES=all \
    PYTHON=python3.11 \
    MS2021_CACHE=/opt/ms2021-cache \
    TORCH_INDEX_URL=${TORCH_INDEX_URL}

WORKDIR /kit
# Dependencies first, so code edits do not reinstall them.
COPY scripts/setup.sh scripts/setup.sh
COPY requirements.txt requirements.txt
RUN bash scripts/setup.sh && rm -rf /root/.cache/pip /var/lib/apt/lists/*

COPY . .
# GPU hosts: the NVIDIA container toolkit mounts the driver; Vulkan also needs its ICD manifest.
RUN if [ "$RENDER" = gpu ]; then \
      mkdir -p /usr/share/vulkan/icd.d && \
      printf '{"file_format_version":"1.0.0","ICD":{"library_path":"libGLX_nvidia.so.0","api_version":"1.3"}}\n' \
        > /usr/share/vulkan/icd.d/nvidia_icd.json; \
    fi && \
    mkdir -p "$XDG_RUNTIME_DIR" && \
    .venv/bin/python tools/make_objects.py && \
    .venv/bin/python -c "from maniskill2021.robots import patched_urdf; patched_urdf(1); patched_urdf(2)"

ENTRYPOINT [".venv/bin/python", "tools/evaluate_policy.py"]
CMD ["--env", "OpenCabinetDrawer-v0", "--level-range", "100-110"]
