"""Where the shared reference data lives: ``../shared/data`` beside the checkout (as CI lays it out)."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
_CANDIDATES = (REPO.parent / "shared" / "data", Path("/work/shared/data"))
SHARED_DATA = next((p for p in _CANDIDATES if p.is_dir()), _CANDIDATES[0])
