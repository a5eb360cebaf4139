import sys

from barn_eval.cli import main

sys.exit(main())
