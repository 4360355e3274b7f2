#!/usr/bin/env bash
# Sets up a virtual environment with selfprior-mj (editable) and its test tools. Safe to rerun.
#
#   VENV=.venv (default)   where the environment goes; point it at an existing one to reuse it
#   PYTHON=python3         the interpreter that creates it (Python >= 3.11)
#   TORCH_SPEC=torch==2.13.0   installed only when the environment has no torch yet
#
# An environment that already has torch (a CUDA build, say) keeps it: the package asks for
# torch>=2.5, which any recent build satisfies, so pip installs nothing more. Without one, this
# installs the CPU build first (on the project's machines a local file; elsewhere add
# `--index-url https://download.pytorch.org/whl/cpu` to TORCH_SPEC), never a multi-GB CUDA build.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PYTHON=${PYTHON:-python3}
TORCH_SPEC=${TORCH_SPEC:-torch==2.13.0}

# System libraries for headless rendering (MUJOCO_GL=egl or osmesa), where they can be installed.
missing=()
for pkg in libegl1 libgl1 libosmesa6; do
  dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ] && command -v dpkg >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing ${missing[*]} (offscreen rendering)"
    apt-get install -y -qq "${missing[@]}" >/dev/null 2>&1 \
      || { apt-get update -qq >/dev/null 2>&1 && apt-get install -y -qq "${missing[@]}" >/dev/null; } \
      || echo "setup: warning: could not install ${missing[*]}; rendering may fail" >&2
  else
    echo "setup: warning: for offscreen rendering run: sudo apt-get install ${missing[*]}" >&2
  fi
fi

[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
PY="$VENV/bin/python"
"$PY" -m pip install -q --disable-pip-version-check --upgrade pip 2>&1 | grep -v -i "warning" || true
if "$PY" -c "import torch" 2>/dev/null; then
  echo "setup: keeping the installed torch $("$PY" -c 'import torch; print(torch.__version__)')"
else
  echo "setup: installing $TORCH_SPEC"
  "$PY" -m pip install -q --disable-pip-version-check $TORCH_SPEC
fi
"$PY" -m pip install -q --disable-pip-version-check -e ".[dev]"
echo "setup: ready ($("$PY" -c 'import selfprior_mj; print("selfprior-mj", selfprior_mj.__version__)') in $VENV)"
