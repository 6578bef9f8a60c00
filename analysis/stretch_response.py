"""Stretch response of a muscle-tendon unit with and without SRS (SPEC section 6).

Same options as ``srs-drake stretch``; for example::

    python analysis/stretch_response.py --activation 0.03 --out results/stretch_low
"""

import sys

from srs_drake.cli import main

if __name__ == "__main__":
    sys.exit(main(["stretch", *sys.argv[1:]]))
