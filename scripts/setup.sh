#!/usr/bin/env bash
# Create .venv at the repository root with bivar and its test tools installed.
# bpy 5.0.1 exists only for Python 3.11, so the venv is made with a 3.11.
set -euo pipefail
cd "$(dirname "$0")/.."
python=""
for candidate in python3.11 python3; do
    if command -v "$candidate" >/dev/null && "$candidate" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
        python=$(command -v "$candidate"); break
    fi
done
if [ -z "$python" ]; then
    echo "setup: needs Python 3.11 (bpy 5.0.1 is built for 3.11 only); none found on PATH" >&2
    exit 1
fi
if [ ! -x .venv/bin/python ]; then
    "$python" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e '.[test]'
echo "setup: .venv ready ($(.venv/bin/python --version))"
