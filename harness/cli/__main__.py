"""``python -m harness.cli``: the ``mtepp`` command."""

import sys

from harness.cli.main import main

sys.exit(main())
