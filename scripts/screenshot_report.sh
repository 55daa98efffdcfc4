#!/usr/bin/env bash
# Screenshot of a p2sim report (index.html written by plant_report::write_report or
# write_diagnosis_report) in headless Chromium.
#
#   scripts/screenshot_report.sh REPORT_DIR [OUT.png] [WIDTHxHEIGHT]
#
# OUT.png defaults to REPORT_DIR/screenshot.png, the window to 1280x2000. Set CHROMIUM to the
# browser binary when it is not `chromium` / `chromium-browser` / `google-chrome` on PATH.
set -euo pipefail

if [[ $# -lt 1 || $# -gt 3 || "$1" == "-h" || "$1" == "--help" ]]; then
    echo "usage: $0 REPORT_DIR [OUT.png] [WIDTHxHEIGHT]" >&2
    exit 2
fi

dir=$1
index="$dir/index.html"
if [[ ! -f "$index" ]]; then
    echo "error: $index not found (write a report first)" >&2
    exit 1
fi
out=${2:-$dir/screenshot.png}
size=${3:-1280x2000}
if [[ ! "$size" =~ ^[0-9]+x[0-9]+$ ]]; then
    echo "error: window size \"$size\" is not WIDTHxHEIGHT" >&2
    exit 2
fi

browser=${CHROMIUM:-}
if [[ -z "$browser" ]]; then
    for b in chromium chromium-browser google-chrome; do
        if command -v "$b" >/dev/null 2>&1; then
            browser=$b
            break
        fi
    done
fi
if [[ -z "$browser" ]] || ! command -v "$browser" >/dev/null 2>&1; then
    echo "error: Chromium is not installed (no chromium, chromium-browser or google-chrome on PATH;" >&2
    echo "       on Debian/Ubuntu: apt-get install chromium, or set CHROMIUM=/path/to/browser)" >&2
    exit 127
fi

abs_index=$(cd "$(dirname "$index")" && pwd)/$(basename "$index")
out_dir=$(dirname "$out")
if [[ ! -d "$out_dir" ]]; then
    echo "error: the directory of $out does not exist" >&2
    exit 1
fi
abs_out=$(cd "$out_dir" && pwd)/$(basename "$out")
profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT

rm -f "$abs_out"
"$browser" --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --hide-scrollbars --user-data-dir="$profile" \
    --screenshot="$abs_out" --window-size="${size/x/,}" "file://$abs_index" >"$profile/chromium.log" 2>&1 || true

if [[ ! -s "$abs_out" ]]; then
    echo "error: $browser wrote no screenshot to $abs_out; its output:" >&2
    tail -n 20 "$profile/chromium.log" >&2
    exit 1
fi
echo "$abs_out"
