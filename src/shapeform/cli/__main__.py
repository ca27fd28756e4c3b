"""``python -m shapeform.cli``: the same as the ``shapeform`` command."""

import sys

from shapeform.cli import main

sys.exit(main())
