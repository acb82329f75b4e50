"""``python -m rpsp_cli``: the ``rpsp`` command."""

import sys

from .cli import main

sys.exit(main())
