"""`python -m services.control.cli`: the `orchard` command without the installed script."""

import sys

from services.control.cli.main import main

sys.exit(main())
