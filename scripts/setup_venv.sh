#!/usr/bin/env bash
# Create (or update) .venv with the pinned dependencies and install the seven RFPID packages.
#   scripts/setup_venv.sh         runtime dependencies
#   scripts/setup_venv.sh --dev   plus the test dependencies (pytest, hypothesis, rosbags, scikit-fuzzy, rotorpy, colcon)
#                                 and the example controller plug-in of examples/rfpid_example_controller; the seven
#                                 packages are installed editable (as colcon's --symlink-install): edits in src/ and
#                                 config/ take effect at once
# Needs python3 >= 3.10 with the venv module (Debian/Ubuntu: apt-get install python3-venv).
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
REQ=requirements.txt
EDITABLE=""
[ "${1:-}" = "--dev" ] && REQ=requirements-dev.txt && EDITABLE="-e"

"$PYTHON" - <<'PY'
import sys
if sys.version_info < (3, 10):
    sys.exit(f"RFPID needs Python 3.10 or newer; {sys.executable} is {sys.version.split()[0]}")
PY
if [ ! -x .venv/bin/python ]; then
  echo "[setup] creating .venv with $("$PYTHON" --version)"
  "$PYTHON" -m venv .venv
fi
# uv installs the pinned wheels in seconds where pip takes about a minute; it is given the index
# settings pip has on this machine (pip.conf, PIP_* variables). Should uv fail, pip does the job.
# --compile-bytecode, as pip does: with PYTHONDONTWRITEBYTECODE set, a venv without .pyc files
# compiles numpy, scipy, numba and rclpy from source in every process it starts.
echo "[setup] installing $REQ into .venv"
.venv/bin/python -m pip install -qq --disable-pip-version-check "uv==0.13.8"   # -qq: errors only
mapfile -t INDEX_ARGS < <(.venv/bin/python - <<'PY'
import subprocess, sys
listed = subprocess.run([sys.executable, "-m", "pip", "config", "list"], capture_output=True, text=True).stdout
for line in listed.splitlines():
    key, _, value = line.partition("=")
    option = key.rsplit(".", 1)[-1]
    if option in ("index-url", "extra-index-url", "find-links"):
        for item in value.strip().strip("'\"").split():
            print(f"--{option}={item}")
PY
)
install() {  # install ARGS...: uv, else pip
  .venv/bin/uv pip install --python .venv/bin/python --quiet --compile-bytecode --index-strategy unsafe-best-match \
    "${INDEX_ARGS[@]}" "$@" \
    || { echo "[setup] uv failed; installing with pip"; .venv/bin/python -m pip install --quiet --disable-pip-version-check "$@"; }
}
install -r "$REQ"
# The data-file links of an earlier --dev setup go first, so that no install writes through them into the source tree.
.venv/bin/python scripts/link_data_files.py .venv --remove
PACKAGES="rfpid_common rfpid_sim rfpid_control rfpid_trajectory rfpid_recording rfpid_experiments rfpid_bringup"
echo "[setup] installing $PACKAGES${EDITABLE:+ (editable)}"
.venv/bin/uv pip install --python .venv/bin/python --quiet --compile-bytecode --no-deps --no-build-isolation --reinstall \
  ${EDITABLE:+-C editable_mode=compat} $(for p in $PACKAGES; do echo $EDITABLE ./src/$p; done) \
  || .venv/bin/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation --force-reinstall \
    ${EDITABLE:+--config-settings editable_mode=compat} $(for p in $PACKAGES; do echo $EDITABLE ./src/$p; done)
if [ -n "$EDITABLE" ]; then
  # An editable install installs no data files: link them into .venv/share, as colcon's --symlink-install does.
  # -C editable_mode=compat: the packages are found through a path entry (.pth), not an import hook, so the test
  # tree's test/<package>/ folders, which share the packages' names, never shadow them.
  .venv/bin/python scripts/link_data_files.py .venv
fi
if [ "$REQ" = requirements-dev.txt ]; then
  # The example controller plug-in (examples/rfpid_example_controller), which the tests fly through every tool.
  echo "[setup] installing examples/rfpid_example_controller"
  .venv/bin/uv pip install --python .venv/bin/python --quiet --compile-bytecode --no-deps --no-build-isolation --reinstall \
    ./examples/rfpid_example_controller \
    || .venv/bin/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
      --force-reinstall ./examples/rfpid_example_controller
fi
rm -rf src/*/build src/*/*.egg-info examples/*/build examples/*/*.egg-info   # setuptools' in-tree leftovers
# The numba kernels compile once, here, into the packages' __pycache__ (the source tree's, for an editable install;
# scripts/compile_kernels.py).
.venv/bin/python scripts/compile_kernels.py
echo "[setup] ready: .venv/bin/rfpid --help"
