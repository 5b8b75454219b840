import sys

from uavbench.cli import main

sys.exit(main())
