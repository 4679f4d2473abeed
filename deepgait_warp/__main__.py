import sys

from deepgait_warp.cli import main

sys.exit(main())
