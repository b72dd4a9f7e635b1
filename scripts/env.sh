# Create or reuse the project virtualenv and install cprm into it (sourced by demo.sh / test.sh).
# Usage: source scripts/env.sh EXTRAS   (EXTRAS: "" or e.g. "test")
# Reinstalls only when pyproject.toml, this file or the extras change.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
CPRM_EXTRAS="${1:-}"
VENV="${CPRM_VENV:-.venv}"
PYTHON_BIN="${PYTHON:-$(command -v python3.11 || command -v python3)}"
if [ ! -x "$VENV/bin/python" ]; then
  "$PYTHON_BIN" -m venv "$VENV"
fi
stamp="$VENV/.cprm-installed-$(cat pyproject.toml scripts/env.sh | sha256sum | cut -c1-16)-${CPRM_EXTRAS:-base}"
if [ ! -f "$stamp" ]; then
  # PyTorch is pinned to 2.13.0, the CPU build this project's machines hold locally; an
  # open range would pull a multi-GB CUDA build. Elsewhere, point CPRM_TORCH_INDEX_URL at
  # PyTorch's CPU wheel index to get the CPU build from there.
  torch_index=()
  [ -n "${CPRM_TORCH_INDEX_URL:-}" ] && torch_index=(--index-url "$CPRM_TORCH_INDEX_URL")
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "${torch_index[@]}" "torch==2.13.0"
  spec="."
  [ -n "$CPRM_EXTRAS" ] && spec=".[$CPRM_EXTRAS]"
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -e "$spec"
  touch "$stamp"
fi
export PATH="$PWD/$VENV/bin:$PATH"
