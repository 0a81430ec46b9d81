"""``python -m tethercontrol.cli``: the ``tethercontrol`` command."""

import sys

from tethercontrol.cli import main

sys.exit(main())
