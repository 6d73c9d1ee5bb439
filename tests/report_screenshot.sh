#!/usr/bin/env bash
# Renders RUN_DIR/report.html in headless Chromium, writes OUT.png, and checks the picture
# is not blank (enough distinct colours, enough non-background pixels: tests/png_check.py).
#
#   tests/report_screenshot.sh RUN_DIR OUT.png [WIDTHxHEIGHT] [FRAGMENT]
#
# FRAGMENT is the URL's fragment the report's player reads (`t=0`, `t=end`, `t=12.5`,
# `tick=40`, `event=3`). The page's script runs before the picture is taken.
# Needs Debian's `chromium` (apt-get install -y chromium) and python3 (standard library
# only). Exit 0 = screenshot taken and non-blank, 1 = blank or unreadable picture, 2 =
# usage or missing tool/file.
set -euo pipefail

usage() { echo "usage: $0 RUN_DIR OUT.png [WIDTHxHEIGHT]" >&2; exit 2; }
[ $# -ge 2 ] || usage
run_dir=$1
out=$2
size=${3:-1280x2400}
fragment=${4:-}
width=${size%x*}
height=${size#*x}

report="$run_dir/report.html"
[ -f "$report" ] || { echo "report_screenshot: no $report (run \`swarm report $run_dir\` first)" >&2; exit 2; }
browser=""
for b in chromium chromium-browser google-chrome; do
    if command -v "$b" >/dev/null 2>&1; then browser=$b; break; fi
done
[ -n "$browser" ] || { echo "report_screenshot: no chromium (apt-get install -y chromium)" >&2; exit 2; }

abs_report=$(cd "$(dirname "$report")" && pwd)/$(basename "$report")
profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
rm -f "$out"
# No network is needed or wanted: the report is self-contained.
timeout 120 "$browser" --headless --no-sandbox --disable-gpu \
    --disable-background-networking --disable-component-update --disable-sync \
    --no-first-run --hide-scrollbars --user-data-dir="$profile" \
    --virtual-time-budget=5000 --run-all-compositor-stages-before-draw \
    --screenshot="$out" --window-size="$width,$height" \
    "file://$abs_report${fragment:+#$fragment}" >/dev/null 2>&1 || true
[ -s "$out" ] || { echo "report_screenshot: $browser wrote no screenshot to $out" >&2; exit 1; }

python3 "$(dirname "$0")/png_check.py" nonblank "$out"
