"""The paper's Example 2: output-feedback tube vs classical MRAC (Fig. 5).

Usage: python examples/example2.py [--outdir DIR] [--no-plot]
"""

import sys

from tmrac.examples import main

if __name__ == "__main__":
    raise SystemExit(main(["example2", *sys.argv[1:]]))
