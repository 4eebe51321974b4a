"""Run the benchmarks: python benchmarks/run.py [--json FILE] [--quick] (same as `projctl bench`)."""

import sys

from projctl.apps.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
