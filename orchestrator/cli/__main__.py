"""`python -m orchestrator.cli`: the drilltwin command."""

import sys

from orchestrator.cli import main

sys.exit(main())
