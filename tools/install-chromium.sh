#!/usr/bin/env bash
# Debian's chromium, for the test that loads report.html in a real headless browser
# (tests/test_report.py). Idempotent: when chromium is on PATH this is one lookup and no network.
set -euo pipefail

if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "aobench: the report test needs Chromium: install it with your package manager (chromium)" >&2
    exit 1
fi
if [ "$(id -u)" -ne 0 ]; then
    echo "aobench: the report test needs Debian's chromium: sudo apt-get install chromium" >&2
    exit 1
fi
echo "aobench: installing Debian's chromium (for the report's browser test)"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends chromium
