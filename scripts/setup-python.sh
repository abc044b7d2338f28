#!/usr/bin/env bash
# One-shot installer for the Python side (fixture generation, cross-checks, benchmarks):
# a virtual environment in .venv with pinned build123d (which brings OpenCASCADE as OCP).
# Usage: bash scripts/setup-python.sh    (idempotent; re-running only checks the install)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r scripts/requirements.txt
.venv/bin/python -c "import build123d, OCP, trimesh, gmsh, distributed, lib3mf, networkx, lxml, cascadio; print('build123d', build123d.__version__, 'and trimesh', trimesh.__version__, 'ready in .venv')"
