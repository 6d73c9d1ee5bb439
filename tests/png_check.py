"""Checks on screenshots, with the standard library only (the PNG is decoded with zlib and
struct): used by tests/report_screenshot.sh and tests/report_slider.sh.

    python3 tests/png_check.py nonblank A.png      exit 1 if the picture looks blank
    python3 tests/png_check.py differ A.png B.png  exit 1 if the pictures are (nearly) equal
"""
import struct
import sys
import zlib


def decode(path):
    """(width, height, bytes per pixel, rows) of an 8-bit RGB or RGBA PNG."""
    data = open(path, "rb").read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        sys.exit(f"png_check: {path} is not a PNG")
    pos, idat = 8, b""
    w = h = depth = ctype = interlace = None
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
        sys.exit(f"png_check: {path}: unsupported PNG (depth {depth}, colour type {ctype})")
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
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return w, h, bpp, rows


def nonblank(path):
    w, h, bpp, rows = decode(path)
    colours, counts = set(), {}
    step = max(1, (w * h) // 400_000)
    k = 0
    for row in rows:
        for x in range(w):
            k += 1
            if k % step:
                continue
            px = row[x * bpp:x * bpp + 3]
            colours.add(px)
            counts[px] = counts.get(px, 0) + 1
    total = sum(counts.values())
    background = max(counts.values()) / total
    print(f"png_check: {path}: {w}x{h}, {len(colours)} distinct colours, "
          f"{100 * (1 - background):.1f}% non-background pixels")
    if len(colours) < 32 or background > 0.985:
        sys.exit(f"png_check: {path} looks blank")


def differ(a, b):
    wa, ha, bpa, ra = decode(a)
    wb, hb, bpb, rb = decode(b)
    if (wa, ha) != (wb, hb):
        print(f"png_check: {a} and {b} differ in size ({wa}x{ha} vs {wb}x{hb})")
        return
    changed = 0
    for y in range(ha):
        if ra[y] == rb[y]:
            continue
        for x in range(wa):
            if ra[y][x * bpa:x * bpa + 3] != rb[y][x * bpb:x * bpb + 3]:
                changed += 1
    share = changed / (wa * ha)
    print(f"png_check: {a} vs {b}: {changed} pixels differ ({100 * share:.2f}%)")
    # The drones' markers and trails move: far more than a clock's digits.
    if changed < 2000:
        sys.exit(f"png_check: {a} and {b} are (nearly) the same picture")


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "nonblank":
        nonblank(sys.argv[2])
    elif len(sys.argv) == 4 and sys.argv[1] == "differ":
        differ(sys.argv[2], sys.argv[3])
    else:
        sys.exit(__doc__)
