#!/usr/bin/env bash
# Renders RUN_DIR/report.html in headless Chromium, writes OUT.png, and checks the picture
# is not blank (enough distinct colours, enough non-background pixels).
#
#   tests/report_screenshot.sh RUN_DIR OUT.png [WIDTHxHEIGHT]
#
# Needs Debian's `chromium` (apt-get install -y chromium) and python3 (standard library
# only: the PNG is decoded with zlib/struct). Exit 0 = screenshot taken and non-blank,
# 1 = blank or unreadable picture, 2 = usage or missing tool/file.
set -euo pipefail

usage() { echo "usage: $0 RUN_DIR OUT.png [WIDTHxHEIGHT]" >&2; exit 2; }
[ $# -ge 2 ] || usage
run_dir=$1
out=$2
size=${3:-1280x2400}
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
    --screenshot="$out" --window-size="$width,$height" \
    "file://$abs_report" >/dev/null 2>&1 || true
[ -s "$out" ] || { echo "report_screenshot: $browser wrote no screenshot to $out" >&2; exit 1; }

python3 - "$out" <<'PY'
import struct, sys, zlib

path = sys.argv[1]
data = open(path, "rb").read()
if data[:8] != b"\x89PNG\r\n\x1a\n":
    sys.exit(f"report_screenshot: {path} is not a PNG")
pos, chunks = 8, {}
idat = b""
while pos < len(data):
    n, kind = struct.unpack(">I4s", data[pos:pos + 8])
    body = data[pos + 8:pos + 8 + n]
    pos += 12 + n
    if kind == b"IHDR":
        w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", body)
    elif kind == b"IDAT":
        idat += body
    elif kind == b"IEND":
        break
if depth != 8 or ctype not in (2, 6) or interlace:
    sys.exit(f"report_screenshot: unsupported PNG (depth {depth}, colour type {ctype})")
bpp = 3 if ctype == 2 else 4
raw = zlib.decompress(idat)
stride = w * bpp
rows, prev = [], bytearray(stride)
for y in range(h):
    f = raw[y * (stride + 1)]
    line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
    for i in range(stride):
        a = line[i - bpp] if i >= bpp else 0
        b = prev[i]
        c = prev[i - bpp] if i >= bpp else 0
        if f == 1: line[i] = (line[i] + a) & 255
        elif f == 2: line[i] = (line[i] + b) & 255
        elif f == 3: line[i] = (line[i] + (a + b) // 2) & 255
        elif f == 4:
            p = a + b - c
            pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
            line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
    rows.append(bytes(line))
    prev = line
colours, counts = set(), {}
step = max(1, (w * h) // 400_000)
k = 0
for row in rows:
    for x in range(0, w, 1):
        k += 1
        if k % step:
            continue
        px = row[x * bpp:x * bpp + 3]
        colours.add(px)
        counts[px] = counts.get(px, 0) + 1
total = sum(counts.values())
background = max(counts.values()) / total
print(f"report_screenshot: {path}: {w}x{h}, {len(colours)} distinct colours, "
      f"{100 * (1 - background):.1f}% non-background pixels")
if len(colours) < 32 or background > 0.985:
    sys.exit("report_screenshot: the screenshot looks blank")
PY
