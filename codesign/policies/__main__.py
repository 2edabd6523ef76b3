"""``python -m codesign.policies``: see :func:`codesign.policies.cli.main`."""

import sys

from codesign.policies.cli import main

if __name__ == "__main__":
    sys.exit(main())
