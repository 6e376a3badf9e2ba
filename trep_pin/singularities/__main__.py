"""``python -m trep_pin.singularities RECIPE ...`` is ``trep-pin singularities RECIPE ...``."""

import sys

from .cli import main

sys.exit(main())
