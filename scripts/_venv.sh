# Sourced by scripts/fly and scripts/test: make sure .venv exists and matches pyproject.toml.
# Creates it when missing, or re-installs when pyproject.toml changed since it was made.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
STAMP="$VENV/.pyproject.sha256"

find_python() {
    for py in "${PYTHON:-}" python3.13 python3.12 python3.11 python3; do
        [ -n "$py" ] || continue
        if command -v "$py" >/dev/null 2>&1 &&
            "$py" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)' 2>/dev/null; then
            echo "$py"
            return 0
        fi
    done
    echo "washout-sim needs Python 3.11 or newer on PATH (or set PYTHON=...)" >&2
    return 1
}

# pip, minus the notes some machines' pip configuration prints about absent local indexes.
pip_install() {
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "$@" 2>&1 |
        { grep -v '^WARNING: Location .* is ignored' || true; } >&2
}

want="$(sha256sum "$ROOT/pyproject.toml" | cut -d' ' -f1)"
have="$(cat "$STAMP" 2>/dev/null || true)"
if [ ! -x "$VENV/bin/python" ] || [ "$want" != "$have" ]; then
    PY="$(find_python)"
    echo "setting up $VENV (first run or pyproject.toml changed) ..." >&2
    [ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
    pip_install --upgrade pip
    pip_install -e "$ROOT[test,cluster]"
    echo "$want" >"$STAMP"
fi
# The package's bytecode, kept fresh: an editable install writes none, and where
# PYTHONDONTWRITEBYTECODE is set Python never writes it either, so every command would
# compile the package again (~0.14 s of each ``fly``; README, Performance). ~0.05 s when fresh.
"$VENV/bin/python" -m compileall -q "$ROOT/washout_sim" >/dev/null
# The flight's kernel built ahead of time (washout_sim/infra/aot.py), so that fly's flight
# process never imports numba (0.3 s of its start); once per change of the kernels, ~10 s.
"$VENV/bin/python" -m washout_sim.infra.aot
export PATH="$VENV/bin:$PATH"
cd "$ROOT"
