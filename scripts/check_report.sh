#!/usr/bin/env bash
# The score report as a browser shows it: a short real run (the HRM cut at --max-steps, so that episodes fail and
# get their thumbnails), its index.html rendered by headless Chromium into OUT/screenshot.png. Fails when the
# browser reports a console message, asks for a file that is missing, or loads fewer pictures than the page shows.
#
#   scripts/check_report.sh              # OUT=results/report_check
#
# Installs Debian's chromium when it is missing (root). Not part of `make test` (a browser and a minute of
# simulation): run it whenever maniskill2021/evaluation/page.py or the run folder's layout changes.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
OUT=${OUT:-results/report_check}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp/xdg-runtime-$(id -u)}
mkdir -p "$XDG_RUNTIME_DIR"

if ! command -v chromium >/dev/null; then
  apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends chromium
fi

TASKS=$($PY -c 'from spec2021 import task_spec; print(*(task_spec(t).env_id for t in ("OpenCabinetDrawer", "PushChair")))')
# shellcheck disable=SC2086  # one env id per word
$PY tools/local_eval.py --policy hrm --tasks $TASKS --splits train test --episodes 1 \
    --max-steps 60 --out "$OUT" --allow-errors
PAGE=$(realpath "$OUT/index.html")
# --v=1 logs every file the page loads (FileURLLoader) and every console message (CONSOLE)
timeout 120 chromium --headless --no-sandbox --disable-gpu --hide-scrollbars --window-size=1280,2400 \
    --screenshot="$OUT/screenshot.png" --enable-logging=stderr --v=1 "file://$PAGE" 2> "$OUT/chromium.log" || true

$PY - "$OUT/chromium.log" "$PAGE" "$OUT/screenshot.png" <<'EOF'
import re
import sys
from pathlib import Path
from urllib.parse import unquote

log, page, shot = Path(sys.argv[1]).read_text(errors="replace"), Path(sys.argv[2]), Path(sys.argv[3])
console = [line for line in log.splitlines() if ":CONSOLE" in line]
loaded = {unquote(url) for url in re.findall(r"FileURLLoader::Start: file://(\S+)", log)}
missing = sorted(url for url in loaded if not Path(url).exists())
shown = set(re.findall(r'<img[^>]* src="([^"]+)"', page.read_text()))
pictures = {url for url in loaded if url.endswith(".png")}
problems = [f"console: {line}" for line in console] + [f"missing: {url}" for url in missing]
if len(pictures) < len(shown):
    problems.append(f"the browser loaded {len(pictures)} pictures, the page shows {len(shown)}")
if not shot.exists() or shot.stat().st_size < 10_000:
    problems.append(f"no screenshot at {shot}")
if problems:
    sys.exit("score report check failed:\n  " + "\n  ".join(problems))
print(f"score report check passed: {len(shown)} pictures shown and loaded, no console message; screenshot {shot}")
EOF
