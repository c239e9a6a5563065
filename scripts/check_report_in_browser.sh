#!/usr/bin/env bash
# Browser check of the HTML report: makes a small simulated set (3 scans, one
# per scene kind), writes the report, renders it headless with Debian's chromium
# (installed with apt-get when missing) to a PNG, and fails when chromium fails or the
# page is blank (too few distinct colours / too little non-white area).
#
# Usage: scripts/check_report_in_browser.sh [OUT_DIR]   (default: a temporary folder)
#   TRUNKLINE=path/to/trunkline to use a given binary (default: cargo build --release).
# The screenshot is OUT_DIR/report.png (kept; look at it).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out=${1:-$(mktemp -d)}
mkdir -p "$out"
if [[ -z "${TRUNKLINE:-}" ]]; then
    (cd "$root" && cargo build --release --quiet --bin trunkline)
    TRUNKLINE="$root/target/release/trunkline"
fi
browser=$(command -v chromium || command -v chromium-browser || true)
if [[ -z "$browser" ]]; then
    echo "check_report_in_browser: installing chromium" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >/dev/null
    apt-get install -y -qq chromium >/dev/null
    browser=$(command -v chromium)
fi

TRUNKLINE="$TRUNKLINE" "$root/scripts/make_dataset.sh" "$out/scans" 3 >/dev/null 2>&1
# A scan with no trunk (points only 5-6 m above the sensor): its map must say so in words.
python3 - "$out/scans/no_trunks.las" <<'PY'
import math, struct, sys
n = 400
pts = [(6 * math.cos(0.05 * k), 6 * math.sin(0.05 * k), 5 + 0.001 * k) for k in range(n)]
scale = 0.001
lo = [min(p[i] for p in pts) for i in range(3)]
hi = [max(p[i] for p in pts) for i in range(3)]
hdr = bytearray(227)
hdr[0:4] = b"LASF"
hdr[24:26] = bytes([1, 2])  # LAS 1.2
hdr[26:58] = b"trunkline browser check".ljust(32, b"\0")
struct.pack_into("<HIIBH", hdr, 94, 227, 227, 0, 0, 20)
struct.pack_into("<I", hdr, 107, n)
struct.pack_into("<3d3d", hdr, 131, scale, scale, scale, 0.0, 0.0, 0.0)
struct.pack_into("<6d", hdr, 179, hi[0], lo[0], hi[1], lo[1], hi[2], lo[2])
with open(sys.argv[1], "wb") as f:
    f.write(hdr)
    for x, y, z in pts:
        f.write(struct.pack("<3iHBBbBH", round(x / scale), round(y / scale), round(z / scale), 0, 0, 1, 0, 0, 0))
PY
inputs=("$out/scans")
# A real ROS 2 recording, when the shared data sits beside the checkout.
mcap="$root/../shared/data/lidar/sloam_ouster_tree_scans.mcap"
[[ -f "$mcap" ]] && inputs+=("$mcap")
# A real registered TLS plot (multi-view: stem map at breast height, DBH histogram).
plot="$root/../shared/data/lidar/TreeLS_pine_plot.laz"
[[ -f "$plot" ]] && inputs+=("$plot")
"$TRUNKLINE" report "${inputs[@]}" -o "$out/report.html" --json "$out/report.json"
grep -q "Nothing to draw: no trunk" "$out/report.html" \
    || { echo "check_report_in_browser: the no-trunk scan's map does not say so" >&2; exit 1; }
if [[ -f "$mcap" ]]; then
    grep -q "sloam_ouster_tree_scans.mcap:/" "$out/report.html" \
        || { echo "check_report_in_browser: the MCAP recording or its topic is not in the report" >&2; exit 1; }
fi
if [[ -f "$plot" ]]; then
    grep -q 'data-figure="dbh-histogram"' "$out/report.html" \
        && grep -q "above the ground" "$out/report.html" \
        || { echo "check_report_in_browser: the registered plot has no DBH histogram or ground-based map" >&2; exit 1; }
fi

profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
rm -f "$out/report.png"
set +e
timeout 120 "$browser" --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$profile" --hide-scrollbars --window-size=1200,3000 \
    --screenshot="$out/report.png" "file://$out/report.html" >"$out/chromium.log" 2>&1
rc=$?
set -e
if [[ $rc -ne 0 ]]; then
    echo "check_report_in_browser: chromium exited with $rc:" >&2
    tail -20 "$out/chromium.log" >&2
    exit 1
fi
[[ -s "$out/report.png" ]] || { echo "check_report_in_browser: no screenshot" >&2; exit 1; }

# Decode the PNG (8-bit RGB/RGBA, non-interlaced, as chromium writes it) with the
# standard library only, and measure how much of it is not white.
python3 - "$out/report.png" <<'PY'
import struct, sys, zlib
data = open(sys.argv[1], "rb").read()
assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
pos, idat, w = 8, b"", 0
while pos < len(data):
    n, kind = struct.unpack(">I4s", data[pos:pos + 8])
    body = data[pos + 8:pos + 8 + n]
    if kind == b"IHDR":
        w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", body)
        assert depth == 8 and ctype in (2, 6) and interlace == 0, f"unsupported PNG {depth} {ctype}"
        bpp = 3 if ctype == 2 else 4
    elif kind == b"IDAT":
        idat += body
    pos += 12 + n
raw = zlib.decompress(idat)
stride = w * bpp
prev = bytearray(stride)
colours, ink, total = set(), 0, 0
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
            p = a + b - c; pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
            line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
    prev = line
    if y % 2 == 0:
        for x in range(0, w, 2):
            px = tuple(line[x * bpp:x * bpp + 3])
            colours.add(px)
            total += 1
            if sum(px) < 720:
                ink += 1
share = ink / total
print(f"check_report_in_browser: {w}x{h} screenshot, {len(colours)} colours, {share * 100:.1f} % non-white")
if len(colours) < 50 or share < 0.03:
    sys.exit("check_report_in_browser: the page looks blank")
PY
echo "check_report_in_browser: ok ($out/report.png)"
