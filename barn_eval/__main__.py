import sys

from barn_eval.cli.app import main

sys.exit(main())
