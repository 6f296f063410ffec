#!/usr/bin/env bash
# Sets linktrack up on a fresh Debian/Ubuntu machine, then runs one job:
#   tools/setup.sh demo   set up, then track the built-in demo and print the accuracy
#   tools/setup.sh test   set up, then run every test (C++ with ctest, Python with pytest)
#   tools/setup.sh        set up only
# Set-up installs what is missing and nothing else: Debian packages with
# apt-get, a virtual environment .venv with tools/requirements.txt from PyPI,
# and the build (build/py: the C++ library, its tests and the Python module,
# installed into .venv). Running it again only rebuilds what changed.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
JOB=${1:-setup}
case "$JOB" in demo|test|setup) ;; *) echo "usage: tools/setup.sh [demo|test|setup]" >&2; exit 2 ;; esac

step() { printf '\n== %s\n' "$*"; }

APT_PACKAGES=(build-essential cmake ninja-build pkg-config
  libvulkan-dev libvulkan1 mesa-vulkan-drivers glslang-tools
  libeigen3-dev libopencv-dev libnlopt-dev libnlopt-cxx-dev libtinygltf-dev nlohmann-json3-dev liburdfdom-dev libmeshoptimizer-dev
  libgtest-dev pybind11-dev python3 python3-venv python3-dev)
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${db:Status-Status}' "$p" 2>/dev/null | grep -qx installed || missing+=("$p")
done
if ((${#missing[@]})); then
  step "installing Debian packages: ${missing[*]}"
  SUDO=""
  if [ "$(id -u)" != 0 ]; then SUDO=sudo; fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  step "creating the virtual environment .venv ($($PY --version))"
  $PY -m venv .venv
fi
REQ_STAMP=.venv/.linktrack-requirements
if ! cmp -s tools/requirements.txt "$REQ_STAMP"; then
  step "installing Python packages from PyPI (tools/requirements.txt)"
  .venv/bin/python -m pip install -q --disable-pip-version-check -r tools/requirements.txt
  cp tools/requirements.txt "$REQ_STAMP"
fi

step "building linktrack (C++ core, shaders, tests, Python module) in build/py"
export CMAKE_BUILD_PARALLEL_LEVEL=${CMAKE_BUILD_PARALLEL_LEVEL:-$(nproc)}
export CMAKE_GENERATOR=${CMAKE_GENERATOR:-Ninja}
.venv/bin/python -m pip install -q --disable-pip-version-check --no-build-isolation --no-deps \
  -Cbuild-dir=build/py \
  -Ccmake.define.LINKTRACK_BUILD_TESTS=ON -Ccmake.define.LINKTRACK_BUILD_TOOLS=ON \
  -Ccmake.define.LINKTRACK_SHARED_DIR="$ROOT/../shared" .
echo "installed: $(.venv/bin/linktrack devices | head -n 3)"

case "$JOB" in
  demo)
    step "demo"
    exec .venv/bin/linktrack demo
    ;;
  test)
    step "C++ tests (ctest)"
    ctest --test-dir build/py --output-on-failure -j "$(nproc)"
    step "Python tests (pytest)"
    exec .venv/bin/python -m pytest -q tests/python
    ;;
esac
