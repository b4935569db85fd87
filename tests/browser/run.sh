#!/usr/bin/env bash
# ctest's browser_console: installs tests/browser's npm packages (npm ci, from the lock file) when
# they are missing, then runs console_test.js. Exit 77 (skipped) without node or chromium.
# Usage: run.sh SPARSECAP SPARSECAP_TOOL OUT_DIR (the screenshot: OUT_DIR/console.png)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
  echo "browser_console: skipped: node or npm is missing (apt-get install nodejs npm)"; exit 77
fi
if [ ! -x /usr/bin/chromium ]; then
  echo "browser_console: skipped: /usr/bin/chromium is missing (apt-get install chromium)"; exit 77
fi
if [ ! -d "$here/node_modules/playwright-core" ]; then
  (cd "$here" && npm ci --no-audit --no-fund >/dev/null)
fi
mkdir -p "$3"
exec node "$here/console_test.js" "$1" "$2" "$3" "$3/console.png"
