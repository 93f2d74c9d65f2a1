"""`python -m mjheli`: the `mjheli` command."""

import sys

from mjheli.cli import main

if __name__ == "__main__":
    sys.exit(main())
