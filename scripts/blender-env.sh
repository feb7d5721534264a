#!/usr/bin/env bash
# Makes .venv-blender/, the Python environment of bench/generate.py's Cycles comparison only: Python 3.11
# (bpy 5.0 wants exactly 3.11), bpy 5.0.1 and the numpy<2 it pins, from PyPI (~400 MB download, ~1 GB on
# disk). Kept apart from .venv because the project runs numpy 2, which bpy 5.0's wheel cannot import.
# Not part of `make setup/test/demo` or CI. Safe to run again: does nothing once bpy imports there.
# Usage: bash scripts/blender-env.sh [VENV] (default .venv-blender; PYTHON picks the interpreter).
set -euo pipefail
VENV=${1:-.venv-blender}
PYTHON=${PYTHON:-python3.11}
BPY=bpy==5.0.1
STAMP="$VENV/.installed-$BPY"
check='import bpy, numpy; print("bpy", bpy.app.version_string, "numpy", numpy.__version__)'
if [ -f "$STAMP" ] && "$VENV/bin/python" -c "$check" 2>/dev/null; then
  exit 0
fi
"$PYTHON" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' || {
  echo "blender-env: bpy 5.0 needs Python 3.11; $PYTHON is $("$PYTHON" --version 2>&1) (set PYTHON=...)" >&2
  exit 1
}
test -x "$VENV/bin/python" || "$PYTHON" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q "$BPY"
"$VENV/bin/python" -c "$check"
touch "$STAMP"
