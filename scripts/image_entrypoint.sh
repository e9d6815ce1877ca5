#!/bin/sh
# The evaluator image's entry point: the 2021 command line (tools/evaluate_policy.py), started isolated (-I), so
# that the entry's folder on PYTHONPATH is never imported by the process that scores.
#
# Started as root (the default), neither side keeps root: the env side runs as the user `evaluator`, the entry as
# an unprivileged uid of its own (59000 and up), and this script only prepares /out and hands the results to its
# owner. /out must not be writable by the entry: group and other write permission are removed from it first.
# Started with --user, everything runs as that user and the run says which protections are missing.
set -u
cd /out 2>/dev/null || { echo "[image] no /out volume mounted" >&2; exit 2; }
if [ "$(id -u)" = 0 ]; then
  export MS2021_ENV_SIDE_USER=evaluator
  chmod go-w /out
fi
/kit/.venv/bin/python -I /kit/tools/evaluate_policy.py "$@"
rc=$?
if [ "$(id -u)" = 0 ]; then
  owner="$(stat -c %u:%g /out)"
  for f in eval_results.csv error.log entry_output.log; do [ -f "$f" ] && chown "$owner" "$f"; done
fi
# nothing the entry started may outlive its run: count what is left besides this script
left=0
for p in /proc/[0-9]*; do
  pid="${p#/proc/}"
  [ "$pid" = "$$" ] && continue
  [ "$pid" = 1 ] && continue
  [ -r "$p/cmdline" ] && [ -n "$(tr -d '\0' < "$p/cmdline" 2>/dev/null)" ] && left=$((left + 1))
done
echo "[image] processes left after the evaluation: $left" >&2
exit $rc
