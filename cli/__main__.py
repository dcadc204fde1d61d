import sys

from drillstring.cli.main import main

sys.exit(main())
