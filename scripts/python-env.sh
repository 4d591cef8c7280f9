#!/usr/bin/env bash
# Makes .venv, the Python the tests call (tests/common: $HYAR_PYTHON or .venv/bin/python), with
# the packages of scripts/requirements.txt. Does nothing when .venv already has them.
set -euo pipefail
cd "$(dirname "$0")/.."
req=scripts/requirements.txt
stamp=.venv/.requirements
if [ -x .venv/bin/python ] && [ -f "$stamp" ] && cmp -s "$req" "$stamp"; then
  exit 0
fi
python3 -m venv .venv
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r "$req"
cp "$req" "$stamp"
echo "python-env: .venv has $(.venv/bin/python --version) and $(grep -v '^#' "$req" | tr '\n' ' ')"
