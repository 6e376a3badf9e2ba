"""``python -m trep_pin`` is the ``trep-pin`` command."""

import sys

from .cli import main

sys.exit(main())
