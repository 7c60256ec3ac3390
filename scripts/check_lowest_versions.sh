#!/usr/bin/env bash
# The course at the lowest versions environment.txt allows, on the oldest supported
# Python: a fresh virtual environment in a temporary folder, every ">=" bound of
# environment.txt pinned to "==" its floor (-e . kept), then the test suite with the
# project's pytest settings (unit tests, doctests and nbval over notebooks/) and
# ruff's lint rules.
#
#   scripts/check_lowest_versions.sh                  # everything
#   scripts/check_lowest_versions.sh tests/test_nn.py # pytest arguments, if given
#
# PYTHON=/path/to/python3.10 chooses the interpreter; by default the script looks for
# python3.10 (pyenv's, then PATH). Run it before raising or lowering any bound.
# Exit status: pytest's (0 when everything passed), or 1 if ruff finds a problem.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"

find_python() {
    if [[ -n "${PYTHON:-}" ]]; then
        echo "$PYTHON"
        return
    fi
    if command -v pyenv >/dev/null 2>&1; then
        local p
        for p in "$(pyenv root)"/versions/3.10.*/bin/python3.10; do
            [[ -x "$p" ]] && { echo "$p"; return; }
        done
    fi
    command -v python3.10 || { echo "no python3.10 found; set PYTHON" >&2; exit 2; }
}
py=$(find_python)
"$py" -c 'import sys; assert sys.version_info[:2] == (3, 10), sys.version' || {
    echo "$py is not Python 3.10 (the oldest version pyproject.toml supports)" >&2
    exit 2
}

tmp=$(mktemp -d "${TMPDIR:-/tmp}/rlbook-lowest.XXXXXX")
trap 'rm -rf "$tmp"' EXIT

# environment.txt with every lower bound pinned: "numpy>=2.0,<3" -> "numpy==2.0"
"$py" - environment.txt >"$tmp/requirements.txt" <<'PY'
import re
import sys

for line in open(sys.argv[1], encoding="utf-8"):
    req = line.split("#", 1)[0].strip()
    if not req:
        continue
    m = re.match(r"^([A-Za-z0-9_.\[\]-]+)\s*([^;]*)$", req)
    floor = m and re.search(r">=\s*([^,\s]+)", m.group(2))
    print(f"{m.group(1)}=={floor.group(1)}" if floor else req)
PY
echo "== pinned requirements ($("$py" --version))"
cat "$tmp/requirements.txt"

"$py" -m venv "$tmp/venv"
venv_py=$tmp/venv/bin/python
"$venv_py" -m pip install --quiet --upgrade pip
"$venv_py" -m pip install --quiet -r "$tmp/requirements.txt"
echo "== installed"
"$venv_py" -m pip list --format=freeze | grep -iE "^($(
    sed -E 's/==.*//' "$tmp/requirements.txt" | grep -v '^-e' | paste -sd'|'
))=="

unset PYTHONPATH  # the venv's editable install of this folder, nothing else
echo "== ruff check"
ruff_status=0
"$tmp/venv/bin/ruff" check . || ruff_status=1
echo "== pytest $*"
status=0
"$venv_py" -m pytest "$@" || status=$?
if [[ $status -eq 0 && $ruff_status -ne 0 ]]; then
    status=1
fi
echo "== lowest versions: exit status $status"
exit "$status"
