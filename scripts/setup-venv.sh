#!/usr/bin/env bash
# Create (or reuse) .venv and install the project with every extra (all) and the test tools,
# pinned by constraints.txt.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip setuptools wheel
.venv/bin/python -m pip install --quiet -c constraints.txt -e ".[all,test]"
# The web view's browser test (tests/test_web.py) drives Debian's chromium through playwright
# (playwright's own browser download is not used). Installed here when missing and run as root;
# without it that one test is skipped, saying why.
if ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup-venv: installing chromium for the web view's browser test (apt-get)" >&2
    if ! { apt-get update -q >/dev/null && DEBIAN_FRONTEND=noninteractive \
           apt-get install -y -q chromium >/dev/null; }; then
      echo "setup-venv: could not install chromium; the browser test will be skipped" >&2
    fi
  else
    echo "setup-venv: chromium is missing (apt-get install chromium, as root); the browser" \
         "test will be skipped" >&2
  fi
fi
