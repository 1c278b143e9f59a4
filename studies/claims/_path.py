"""Put the studies' folder on ``sys.path`` (the claims read ``_rules`` and ``_common`` there)."""

import sys
from pathlib import Path

STUDIES_DIR = Path(__file__).resolve().parents[1]
if str(STUDIES_DIR) not in sys.path:
    sys.path.insert(0, str(STUDIES_DIR))
