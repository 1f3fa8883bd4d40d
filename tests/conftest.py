import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from leaks import no_leaks  # noqa: E402,F401  (fixture)
