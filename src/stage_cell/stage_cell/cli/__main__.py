"""``python -m stage_cell.cli``: the ``stagecell`` command."""

import sys

from stage_cell.cli import main

sys.exit(main())
