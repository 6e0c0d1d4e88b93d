"""`python -m homie_linkemu` is `homie-linkemu`."""

import sys

from .cli import main

sys.exit(main())
