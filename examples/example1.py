"""The paper's Example 1: tube vs classical MRAC for r = +3 and r = -3 (Figs. 2-4).

Usage: python examples/example1.py [--outdir DIR] [--no-plot]
"""

import sys

from tmrac.examples import main

if __name__ == "__main__":
    raise SystemExit(main(["example1", *sys.argv[1:]]))
