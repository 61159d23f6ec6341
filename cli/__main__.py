"""`python -m cli`: the `orchard` command without the installed script."""

import sys

from cli.main import main

sys.exit(main())
