#!/usr/bin/env bash
# The browser test of MLflow's UI (tests/test_mlflow_browser.py, marked slow): installs Debian's
# Chromium where it is missing (as root, with apt-get), then runs the test in the project's Python.
#   tools/browser_test.sh            # from the repository root, in the venv of the set-up command
#   tools/browser_test.sh -x -s      # extra arguments go to pytest
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "tools/browser_test.sh: chromium is not installed; as root: apt-get install chromium" >&2
    exit 1
  fi
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
chromium --version
exec python -m pytest -m slow -q tests/test_mlflow_browser.py "$@"
