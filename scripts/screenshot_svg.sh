#!/usr/bin/env bash
# Renders an SVG (e.g. `swarmbridge frames … --out fig.svg`) in headless Chromium and saves a PNG
# screenshot, to check a drawing as a real browser shows it.
#   scripts/screenshot_svg.sh FILE.svg OUT.png
# Needs Debian's `chromium` package (`apt-get install -y chromium` as root).
set -euo pipefail
[ $# -eq 2 ] || { echo "usage: $0 FILE.svg OUT.png" >&2; exit 2; }
svg="$(realpath "$1")"
out="$(realpath -m "$2")"
browser="$(command -v chromium || command -v chromium-browser || true)"
[ -n "$browser" ] || { echo "$0: chromium not found (apt-get install -y chromium)" >&2; exit 1; }
# The window is the SVG's own size, read from its root element.
read -r width height < <(python3 - "$svg" <<'PY'
import re, sys
head = open(sys.argv[1], encoding="utf-8").read(2000)
w = re.search(r'<svg[^>]*\swidth="([0-9.]+)"', head)
h = re.search(r'<svg[^>]*\sheight="([0-9.]+)"', head)
print(round(float(w.group(1))) if w else 1200, round(float(h.group(1))) if h else 800)
PY
)
profile="$(mktemp -d)"
trap 'rm -rf "$profile"' EXIT
# --no-sandbox: root in a container has no user namespace for Chromium's sandbox.
"$browser" --headless --no-sandbox --disable-gpu --hide-scrollbars --user-data-dir="$profile" \
  --window-size="$width,$height" --screenshot="$out" "file://$svg" >/dev/null 2>&1
[ -s "$out" ] || { echo "$0: chromium wrote no screenshot" >&2; exit 1; }
echo "$out (${width}x${height})"
