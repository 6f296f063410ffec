#!/usr/bin/env bash
# Sets linktrack up on a fresh Debian/Ubuntu machine, then runs one job:
#   tools/setup.sh demo   set up, then track the built-in demo and print the accuracy
#   tools/setup.sh test   set up, then run every test (C++ with ctest, Python with pytest)
#   tools/setup.sh test-sanitize
#                         set up, then build the C++ tests and the Python module with
#                         AddressSanitizer and UndefinedBehaviorSanitizer (build/sanitize)
#                         and run both test suites on that build
#   tools/setup.sh fuzz [SECONDS [FUZZER...]]
#                         install clang, then build and run the parsers' fuzzers
#                         (tools/fuzz.sh, SECONDS each, default 60)
#   tools/setup.sh install PREFIX
#                         set up, then install the C++ library, its headers and its
#                         CMake package under PREFIX (build/cpp) and build and run
#                         tests/consumer against that install
#   tools/setup.sh        set up only
# Set-up installs what is missing and nothing else: Debian packages with
# apt-get, a virtual environment .venv with tools/requirements.txt from PyPI,
# and the build (build/py: the C++ library, its tests and the Python module,
# installed into .venv). Running it again only rebuilds what changed.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
JOB=${1:-setup}
USAGE="usage: tools/setup.sh [demo|test|test-sanitize|fuzz|setup|install PREFIX]"
case "$JOB" in demo|test|test-sanitize|fuzz|setup) ;; install) [ $# -ge 2 ] || { echo "$USAGE" >&2; exit 2; } ;;
  *) echo "$USAGE" >&2; exit 2 ;; esac

step() { printf '\n== %s\n' "$*"; }

APT_PACKAGES=(build-essential cmake ninja-build pkg-config
  libvulkan-dev libvulkan1 mesa-vulkan-drivers glslang-tools
  libeigen3-dev libopencv-dev libnlopt-dev libnlopt-cxx-dev libtinygltf-dev nlohmann-json3-dev liburdfdom-dev libmeshoptimizer-dev
  libgtest-dev pybind11-dev python3 python3-venv python3-dev)
# The fuzzers only: clang with libFuzzer and the sanitizer runtimes.
if [ "$JOB" = fuzz ]; then APT_PACKAGES+=(clang libclang-rt-dev); fi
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

if [ "$JOB" = fuzz ]; then
  shift
  LINKTRACK_FUZZ_SETUP_DONE=1 exec bash tools/fuzz.sh "$@"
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
  install)
    # The C++ library, its headers and its CMake package under PREFIX (a
    # plain CMake build of its own in build/cpp: the Python build installs
    # the module only), then tests/consumer built against that install.
    PREFIX=$(mkdir -p "$2" && cd "$2" && pwd)
    step "building the C++ package in build/cpp"
    cmake -S . -B build/cpp -DCMAKE_BUILD_TYPE=Release -DLINKTRACK_INSTALL=ON -DLINKTRACK_BUILD_PYTHON=OFF \
      -DLINKTRACK_BUILD_TESTS=OFF -DLINKTRACK_BUILD_TOOLS=OFF >/dev/null
    cmake --build build/cpp
    step "installing into $PREFIX"
    cmake --install build/cpp --prefix "$PREFIX" >/dev/null
    step "checking the install: tests/consumer with find_package(linktrack)"
    cmake -S tests/consumer -B build/consumer -DCMAKE_PREFIX_PATH="$PREFIX" >/dev/null
    cmake --build build/consumer
    if [ -f ../shared/data/sample-snake8/sequence.json ]; then
      build/consumer/readme_example ../shared/data/sample-snake8
      build/consumer/track_example ../shared/data/sample-snake8 --frames 4 --quiet
    else
      build/consumer/track_example --help >/dev/null
    fi
    echo "installed: $PREFIX (find_package(linktrack) with -DCMAKE_PREFIX_PATH=$PREFIX)"
    ;;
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
  test-sanitize)
    # gcc's ASan + UBSan over the library, the C++ tests and the Python module;
    # the Python tests run the module through PYTHONPATH with libasan preloaded
    # (the interpreter itself is not instrumented). Leak checks are off for
    # Python, which keeps its own objects to the end.
    step "building with AddressSanitizer + UndefinedBehaviorSanitizer in build/sanitize"
    SAN="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
    cmake -S . -B build/sanitize -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS="$SAN" \
      -DCMAKE_EXE_LINKER_FLAGS="$SAN" -DCMAKE_SHARED_LINKER_FLAGS="$SAN" -DLINKTRACK_BUILD_TOOLS=OFF \
      -DLINKTRACK_INSTALL=OFF -DPython_EXECUTABLE="$ROOT/.venv/bin/python" \
      -DLINKTRACK_SHARED_DIR="$ROOT/../shared" >/dev/null
    cmake --build build/sanitize
    export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
    step "C++ tests (ctest) with the sanitizers"
    ASAN_OPTIONS=detect_leaks=1 ctest --test-dir build/sanitize --output-on-failure -j "$(nproc)"
    step "Python tests (pytest) with the sanitizers"
    LD_PRELOAD="$(gcc -print-file-name=libasan.so) $(gcc -print-file-name=libubsan.so)" \
      ASAN_OPTIONS=detect_leaks=0 PYTHONPATH="$ROOT/build/sanitize/python" \
      exec .venv/bin/python -m pytest -q -p no:cacheprovider tests/python
    ;;
esac
