#!/usr/bin/env bash
# Every test of tmrac: installs what they need, then the C++ tests (CTest,
# plain and under AddressSanitizer + UBSan) and the Python tests (pytest).
# PYTHON selects the interpreter (default: python3).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}

"$PY" -m pip install --quiet --disable-pip-version-check ".[test]" "cmeel-eigen>=3.4,<4" "cmake>=3.18" ninja

if [ ! -f /usr/include/doctest/doctest.h ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq doctest-dev >/dev/null
  else
    echo "The C++ tests need doctest: sudo apt-get install doctest-dev" >&2
    exit 1
  fi
fi

cmake_tests() {  # build dir, ctest arguments, then CMake arguments
  local dir=$1 ctest_args=$2
  shift 2
  cmake -S . -B "$dir" -G Ninja -DTMRAC_BUILD_TESTS=ON -DPython_EXECUTABLE="$(command -v "$PY")" "$@" >/dev/null
  cmake --build "$dir" -j 2
  # shellcheck disable=SC2086
  ctest --test-dir "$dir" --output-on-failure $ctest_args
}
cmake_tests build/cpp "" -DCMAKE_BUILD_TYPE=Release
cmake_tests build/cpp-sanitize "-LE soak" -DCMAKE_BUILD_TYPE=Debug -DTMRAC_SANITIZE=ON

# The installed package: a separate project finds it with find_package(tmrac) and runs.
rm -rf build/install build/consumer
cmake --install build/cpp --prefix build/install >/dev/null
eigen_prefix=$("$PY" -m cmeel cmake 2>/dev/null)
cmake -S examples/cpp/consumer -B build/consumer -G Ninja \
  -DCMAKE_PREFIX_PATH="$PWD/build/install;$eigen_prefix" >/dev/null
cmake --build build/consumer
./build/consumer/embed_loop

"$PY" -m pytest -q "$@"
