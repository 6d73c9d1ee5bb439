#!/usr/bin/env bash
# The report plays the flight in a real browser: renders RUN_DIR/report.html in headless
# Chromium with the player's slider at the start (`#t=0`) and at the end (`#t=end`), checks
# that both screenshots are non-blank and that they differ (the drones' markers and trails
# moved), and leaves them as OUT_DIR/start.png and OUT_DIR/end.png.
#
#   tests/report_slider.sh RUN_DIR OUT_DIR
#
# Needs chromium and python3 (tests/report_screenshot.sh). Exit 0 = both taken, non-blank
# and different; 1 = a check failed; 2 = usage or missing tool/file.
set -euo pipefail
[ $# -eq 2 ] || { echo "usage: $0 RUN_DIR OUT_DIR" >&2; exit 2; }
here=$(dirname "$0")
mkdir -p "$2"
# The top of the page: the header and the two trajectory views with the player's bar.
bash "$here/report_screenshot.sh" "$1" "$2/start.png" 1280x1100 "t=0"
bash "$here/report_screenshot.sh" "$1" "$2/end.png" 1280x1100 "t=end"
python3 "$here/png_check.py" differ "$2/start.png" "$2/end.png"
