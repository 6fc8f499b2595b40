import sys

from splinesynth.cli.main import main

sys.exit(main())
