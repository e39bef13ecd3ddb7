"""``python -m netfeat.bench``: the benchmark without the ``netfeat`` command."""

import sys

from .cli import main

sys.exit(main())
