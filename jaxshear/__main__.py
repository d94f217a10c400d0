import sys

from jaxshear.cli import main

sys.exit(main())
