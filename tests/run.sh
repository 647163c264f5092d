#!/usr/bin/env bash
# Every test of tmrac: installs what they need, then the style checks, the API reference
# build, the C++ tests (CTest, plain and under AddressSanitizer + UBSan), the installed
# C++ package and the Python tests (pytest).
# PYTHON selects the interpreter (default: python3). Extra arguments go to pytest.
# TMRAC_SOAK_STEPS sets the C++ soak's steps per controller (default 1e8, about 12 s).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}

start=$SECONDS
stage_name=""
stage_start=$SECONDS
summary=()
stage() {  # one line per stage, with the time since the start
  if [ -n "$stage_name" ]; then summary+=("$(printf '%4ds  %s' $((SECONDS - stage_start)) "$stage_name")"); fi
  stage_name=$1
  stage_start=$SECONDS
  printf '== [%4ds] %s\n' $((SECONDS - start)) "$stage_name"
}
finish() {
  stage "done"
  printf '%s\n' "${summary[@]}"
  printf '%4ds  total\n' $((SECONDS - start))
}

stage "install the build tools (pip: cmeel-eigen, cmake, ninja) and doctest"
"$PY" -m pip install --quiet --disable-pip-version-check "cmeel-eigen>=3.4,<4" "cmake>=3.18" ninja
if [ ! -f /usr/include/doctest/doctest.h ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq doctest-dev >/dev/null
  else
    echo "The C++ tests need doctest: sudo apt-get install doctest-dev" >&2
    exit 1
  fi
fi

cmake_tests() {  # build dir, ctest arguments, targets, then CMake arguments
  local dir=$1 ctest_args=$2 targets=$3
  shift 3
  cmake -S . -B "$dir" -G Ninja -DTMRAC_BUILD_TESTS=ON -DPython_EXECUTABLE="$(command -v "$PY")" "$@" >/dev/null
  # shellcheck disable=SC2086
  cmake --build "$dir" -j 2 --target $targets
  # shellcheck disable=SC2086
  ctest --test-dir "$dir" --output-on-failure -j 2 $ctest_args
}

# The Release C++ tests need no Python package: they build and run in the background while
# the package installs and the Python tests run, so that both cores stay busy (about a minute
# and a half less on two cores); their output is shown when they end.
mkdir -p build
cmake_tests build/cpp "" all -DCMAKE_BUILD_TYPE=Release >build/cpp-release.log 2>&1 &
release=$!
trap 'kill "$release" 2>/dev/null || true' EXIT
echo "   (C++ tests, Release: building and running in the background, log in build/cpp-release.log)"

stage "install the package (pip, builds the extension)"
"$PY" -m pip install --quiet --disable-pip-version-check ".[test,dask]"

stage "style: ruff (lint, format) and clang-format, read-only"
PYTHON="$PY" bash tests/lint.sh

stage "API reference: Sphinx over the docstrings, warnings as errors"
PYTHON="$PY" bash docs/build.sh

stage "Python tests (pytest, one worker per core: pytest-xdist)"
"$PY" -m pytest -q -n auto "$@"

stage "C++ tests, Debug under AddressSanitizer + UBSan (build and run, no soak)"
# -g1: line tables are all a sanitizer report needs, and the build is a fifth faster.
# Release only (each tens of seconds to minutes unoptimised, about a second there): the soak,
# the two order-200 cases, the custom-basis example's 30 s wing-rock run, the box QP's
# brute-force and 10^4-problem sweeps, the basis closed loops, the MIMO no-malloc sweep over
# every configuration and the MIMO fixed-vs-dynamic runs. Their code paths run under
# the sanitizers in the smaller cases. The no-malloc programs (a proof about allocation, not
# memory errors: Release runs them) are not built here either: their one translation unit of
# every configuration takes three minutes to compile unoptimised, a third of this stage.
# (A regex without spaces: the arguments are split.)
slow='large.order|example_custom_basis|box_qp:.brute.force|box_qp:.random.problems|basis:.closed.loops|basis:.25.RBFs|BoxQP<M>.and|mimo.fixed|no_malloc'
cmake_tests build/cpp-sanitize "-LE soak -E $slow" \
  "tmrac_tests example_embed_loop example_custom_objective example_c_embed_loop tmrac_c_tests" \
  -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG=-g1 -DTMRAC_SANITIZE=ON

# After the sanitizer stage, which starts while the Release job may still be finishing (its
# last test programs and the soak leave a core idle).
stage "C++ tests, Release (the background job, with the soak)"
release_status=0
wait "$release" || release_status=$?
cat build/cpp-release.log
if [ "$release_status" != 0 ]; then
  echo "C++ tests, Release: failed (status $release_status)" >&2
  exit "$release_status"
fi

# The installed package: a separate project finds it with find_package(tmrac) and runs.
stage "installed C++ package: find_package(tmrac) from examples/cpp/consumer"
rm -rf build/install build/consumer
cmake --install build/cpp --prefix build/install >/dev/null
eigen_prefix=$("$PY" -m cmeel cmake 2>/dev/null)
cmake -S examples/cpp/consumer -B build/consumer -G Ninja \
  -DCMAKE_PREFIX_PATH="$PWD/build/install;$eigen_prefix" >/dev/null
cmake --build build/consumer
./build/consumer/embed_loop
# The installed C API (libtmrac_c, tmrac/tmrac.h): the C example built as a user would, with cc.
c_libdir=$(dirname "$(find build/install -name 'libtmrac_c.so' | head -n 1)")
cc -std=c99 -Wall -Wextra -Werror examples/c/embed_loop.c -I build/install/include \
  -L "$c_libdir" -ltmrac_c -lm -o build/consumer/embed_loop_c
LD_LIBRARY_PATH="$c_libdir" ./build/consumer/embed_loop_c

finish
