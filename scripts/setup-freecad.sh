#!/usr/bin/env bash
# Installs FreeCAD's console (freecadcmd) from the distribution for scripts/freecad_check.py.
# Where the package or root access is missing, says so and exits 0: the FreeCAD check is then
# skipped (the OpenCASCADE cross-check in .venv does not need it).
# Usage: bash scripts/setup-freecad.sh
set -uo pipefail
if command -v freecadcmd > /dev/null; then
  echo "freecadcmd ready: $(command -v freecadcmd)"
  exit 0
fi
SUDO=""
if [ "$(id -u)" != 0 ]; then
  if command -v sudo > /dev/null; then SUDO="sudo -n"; else
    echo "skipped: FreeCAD needs root to install (apt-get install freecad-python3)"; exit 0; fi
fi
if ! command -v apt-get > /dev/null; then
  echo "skipped: no apt-get here; install FreeCAD 0.20+ so that freecadcmd is on PATH"
  exit 0
fi
export DEBIAN_FRONTEND=noninteractive
if $SUDO apt-get install -y -q --no-install-recommends freecad-python3 > /tmp/freecad-apt.log 2>&1 \
   || { $SUDO apt-get update -q > /dev/null 2>&1 && \
        $SUDO apt-get install -y -q --no-install-recommends freecad-python3 > /tmp/freecad-apt.log 2>&1; }; then
  echo "freecadcmd ready: $(command -v freecadcmd)"
else
  echo "skipped: apt-get could not install freecad-python3 (see /tmp/freecad-apt.log)"
fi
exit 0
