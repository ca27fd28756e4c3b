"""``python -m shapeform``: the same as the ``shapeform`` command."""

import sys

from shapeform.cli import main

sys.exit(main())
