"""
The real city extracts of the tests: where they are, and the skip when they are absent.

``../shared/data`` next to the repository holds them on the project's machines (see its
PROVENANCE.md); a user's clone has no ``../shared``, and the tests that need one skip with
:data:`ABU_DHABI_MISSING` as the reason. A helper of the tests (not a test file).
"""

import pathlib
from typing import Optional

ABU_DHABI_NAME = 'abudhabi_downtown_osm.geojson'
ABU_DHABI_MISSING = (f'{ABU_DHABI_NAME} not found in ../shared/data next to the repository '
                     '(a clone without ../shared)')


def abu_dhabi_path() -> Optional[pathlib.Path]:
    """Find ``<repo>/../shared/data/abudhabi_downtown_osm.geojson``, or None."""
    for parent in pathlib.Path(__file__).resolve().parents:
        candidate = parent / '..' / 'shared' / 'data' / ABU_DHABI_NAME
        if candidate.is_file():
            return candidate.resolve()
    return None
