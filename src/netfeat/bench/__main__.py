"""``python -m netfeat.bench``: the benchmark without the ``netfeat`` command."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
