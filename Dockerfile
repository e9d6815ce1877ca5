# The evaluator image: Debian 12 + Python 3.11, installed by the same scripts/setup.sh as `make setup`
# (run-time packages only), results written to the /out volume. It starts as root and drops both sides of the
# evaluation (scripts/image_entrypoint.sh): the env side runs as the user `evaluator`, the entry as an
# unprivileged uid of its own; with --user everything runs as that user, less protected (the run says so).
#
#   docker build -t ms2021-eval .                                    # CPU hosts: renders with Mesa lavapipe
#   mkdir -p out && docker run --rm --network none -v "$PWD/out:/out" ms2021-eval \
#       --env "$ENV_ID" --level-range 100-110                        # -> out/eval_results.csv, out/error.log
#   docker run --rm --network none -v "$PWD/entry:/entry:ro" -e PYTHONPATH=/entry -v "$PWD/out:/out" ms2021-eval --env "$ENV_ID"
#   docker build -t ms2021-eval:gpu --build-arg RENDER=gpu .         # GPU hosts: NVIDIA Vulkan ICD registered
#   docker run --rm --gpus all -e NVIDIA_DRIVER_CAPABILITIES=all ms2021-eval:gpu --env "$ENV_ID"
# (ENV_ID: a registered env id; `docker run --rm --entrypoint /kit/.venv/bin/python ms2021-eval -m spec2021` lists them)
#
# scripts/check_image.sh builds this image and smoke-runs it.
FROM python:3.11-slim-bookworm

ARG RENDER=cpu
# Build arguments only (not in the run-time environment). torch must be the CPU build: PyPI's default Linux
# wheel pulls several GB of CUDA libraries, and setup.sh refuses to fall back to it silently.
ARG TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu
ARG EVALUATOR_UID=1000
# Per-user caches (Mesa's shader cache, matplotlib) under /tmp, never in the /out volume: a `--user` without a
# passwd entry gets HOME=/out from podman.
ENV PYTHONUNBUFFERED=1 \
    XDG_RUNTIME_DIR=/tmp/xdg-runtime-evaluator \
    XDG_CACHE_HOME=/tmp/cache \
    XDG_CONFIG_HOME=/tmp/config \
    NVIDIA_DRIVER_CAPABILITIES=all \
    MS2021_CACHE=/opt/ms2021-cache

WORKDIR /kit
# Dependencies first, so code edits do not reinstall them.
COPY scripts/setup.sh scripts/setup.sh
COPY requirements.txt requirements.txt
RUN RUNTIME_ONLY=1 bash scripts/setup.sh && \
    apt-get clean && rm -rf /root/.cache/pip /var/lib/apt/lists/*

COPY . .
# The kit itself (pyproject.toml), editable in /kit; its dependencies are all installed above.
RUN RUNTIME_ONLY=1 SKIP_SYSTEM_PACKAGES=1 bash scripts/setup.sh
# GPU hosts: the NVIDIA container toolkit mounts the driver; Vulkan also needs its ICD manifest.
# The caches are generated here, as root, and must stay readable by whichever user runs the image.
RUN if [ "$RENDER" = gpu ]; then \
      mkdir -p /usr/share/vulkan/icd.d && \
      printf '{"file_format_version":"1.0.0","ICD":{"library_path":"libGLX_nvidia.so.0","api_version":"1.3"}}\n' \
        > /usr/share/vulkan/icd.d/nvidia_icd.json; \
    fi && \
    groupadd --gid "$EVALUATOR_UID" evaluator && \
    useradd --no-log-init --create-home --uid "$EVALUATOR_UID" --gid "$EVALUATOR_UID" evaluator && \
    install -d -m 0700 -o evaluator -g evaluator "$XDG_RUNTIME_DIR" && \
    install -d -m 0755 -o evaluator -g evaluator /out && \
    .venv/bin/python tools/make_objects.py && \
    .venv/bin/python -c "from maniskill2021.robots import patched_urdf; patched_urdf(1); patched_urdf(2)" && \
    .venv/bin/python -m compileall -q spec2021 maniskill2021 submission tools user_solution.py

# The 2021 command line writes ./eval_results.csv and ./error.log: here, into the /out volume. No USER: the entry
# point starts as root only to give each side its own unprivileged uid (image_entrypoint.sh).
WORKDIR /out
VOLUME /out
ENTRYPOINT ["/kit/scripts/image_entrypoint.sh"]
CMD ["--help"]
