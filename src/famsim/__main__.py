import sys

from famsim.cli import main

sys.exit(main())
