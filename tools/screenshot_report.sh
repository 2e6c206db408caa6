#!/bin/sh
# Screenshot of the first screen of a comparison report, as a reader opening it sees it.
#
#   tools/screenshot_report.sh [REPORT_HTML] [OUT_PNG]
#
# Defaults: reports/report.html -> ${TMPDIR:-/tmp}/ubf-verify-report-first-screen.png, outside
# the checkout, so a screenshot never shows up in git status. Needs a headless Chromium
# (Debian/Ubuntu: apt-get update && apt-get install -y chromium). The picture is not committed.
set -eu
report=${1:-reports/report.html}
out=${2:-${TMPDIR:-/tmp}/ubf-verify-report-first-screen.png}
[ -f "$report" ] || { echo "error: no report at $report (run: ubf-verify compare)" >&2; exit 2; }
browser=$(command -v chromium || command -v chromium-browser || command -v google-chrome || true)
[ -n "$browser" ] || { echo "error: no chromium on PATH (apt-get install -y chromium)" >&2; exit 2; }
profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
url="file://$(cd "$(dirname "$report")" && pwd)/$(basename "$report")"
case "$out" in /*) target=$out ;; *) target=$(pwd)/$out ;; esac
"$browser" --headless --no-sandbox --disable-gpu --disable-background-networking \
    --disable-component-update --disable-sync --no-first-run --user-data-dir="$profile" \
    --hide-scrollbars --screenshot="$target" --window-size=1280,900 "$url" >/dev/null 2>&1
[ -s "$target" ] || { echo "error: chromium wrote no screenshot" >&2; exit 1; }
echo "wrote $target"
