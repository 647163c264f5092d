#!/usr/bin/env bash
# Style checks, read-only: ruff (lint and format) over the Python, clang-format over the C++.
# Installs the pinned tools from PyPI (a formatter's output changes between versions).
# PYTHON selects the interpreter (default: python3). To apply the fixes instead:
#   ruff format . && ruff check --fix . && clang-format -i $(git ls-files '*.hpp' '*.cpp')
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}

"$PY" -m pip install --quiet --disable-pip-version-check "ruff==0.17.7" "clang-format==23.1.5"
clang_format=$("$PY" -c 'import clang_format; print(clang_format.get_executable("clang-format"))')

# The project's own Python: from git in a clone (a venv made inside it is not checked), else all.
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  mapfile -t py < <(git ls-files -- '*.py' '*.pyi')
else
  py=(.)
fi
status=0
echo "lint: ruff check" >&2
"$PY" -m ruff check "${py[@]}" || status=1
echo "lint: ruff format --check" >&2
"$PY" -m ruff format --check "${py[@]}" || status=1
echo "lint: clang-format --dry-run" >&2
# The C++ under cpp/, bench/ and examples/cpp (not build trees), from git or, outside a clone, find.
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  mapfile -t cxx < <(git ls-files -- 'cpp/*.hpp' 'cpp/*.cpp' 'bench/*.hpp' 'bench/*.cpp' \
                                     'examples/cpp/*.hpp' 'examples/cpp/*.cpp')
else
  mapfile -t cxx < <(find cpp bench examples/cpp -name '*.hpp' -o -name '*.cpp' | sort)
fi
"$clang_format" --style=file --dry-run -Werror "${cxx[@]}" || status=1
exit "$status"
