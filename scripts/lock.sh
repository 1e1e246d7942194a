#!/usr/bin/env bash
# Rewrites constraints.txt from the current .venv (run after changing dependencies).
set -euo pipefail
cd "$(dirname "$0")/.."
{
  echo "# Tested versions: pip install -c constraints.txt -e '.[dev]'. Regenerate with scripts/lock.sh."
  .venv/bin/pip freeze --exclude-editable | grep -v -i '^hri-console'
} > constraints.txt
