import sys

from meshfix.cli import main

sys.exit(main())
