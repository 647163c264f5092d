#!/usr/bin/env bash
# The API reference: Sphinx + numpydoc over the installed tmrac, every warning an error.
# Installs the "docs" extra of pyproject.toml (without rebuilding tmrac), then builds HTML
# into build/docs (or $1). Offline apart from PyPI: no intersphinx, a built-in theme.
# PYTHON selects the interpreter (default: python3); tmrac must be importable by it
# (pip install ., or PYTHONPATH=python with a built python/tmrac/_core*.so).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
out=${1:-build/docs}

mapfile -t reqs < <("$PY" - <<'PYEOF'
try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11; tomli is a dependency of tmrac there
    import tomli as tomllib
with open("pyproject.toml", "rb") as f:
    print("\n".join(tomllib.load(f)["project"]["optional-dependencies"]["docs"]))
PYEOF
)
"$PY" -m pip install --quiet --disable-pip-version-check "${reqs[@]}"

rm -rf "$out"
# -W: warnings are errors; --keep-going: report all of them; -n: broken references too;
# -E: read every source again (autodoc output depends on the installed package).
"$PY" -m sphinx -W --keep-going -n -E -q -b html docs/api "$out"
echo "API reference: $out/index.html" >&2
