import sys

from rnrnav.cli import main

sys.exit(main())
