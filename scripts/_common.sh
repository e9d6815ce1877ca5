# Sourced by the training scripts: the interpreter, thread and renderer set-up, and the weight-file stem of a task.
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}  # one thread per process: runs share the small CPU better
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp/xdg-runtime-$(id -u)}
mkdir -p "$XDG_RUNTIME_DIR"
# the task name, lower case, without "OpenCabinet" (door, drawer, pushchair, movebucket): weights/<stem>_il_s<seed>.pt
SHORT=$(echo "$ENV_ID" | sed -E 's/-v[0-9]+$//; s/OpenCabinet//' | tr 'A-Z' 'a-z')
