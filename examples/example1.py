"""The paper's Example 1: tube vs classical MRAC for r = +3 and r = -3 (Figs. 2-4)."""

from tmrac.examples import main

if __name__ == "__main__":
    raise SystemExit(main())
