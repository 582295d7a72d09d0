"""Where the shared reference data lives: ``../shared/data`` beside the checkout, as CI lays it out.

There is no other place to look and no skipping: a test that needs the data fails at import, naming the
path, when it is missing.
"""

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"

if not SHARED_DATA.is_dir():
    raise RuntimeError(
        f"shared test data not found at {SHARED_DATA}: the shared folder must lie beside the checkout "
        "(../shared/data), as CI lays it out"
    )
