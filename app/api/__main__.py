"""``python -m app.api [serve options]``: ``abbra serve`` (:mod:`app.serve`) alone."""

import sys

from app.serve import main

sys.exit(main())
