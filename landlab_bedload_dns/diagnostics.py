"""Warnings and the logger of the package.

Runs report what a user should know through Python's ``warnings`` (categories
below, so that they can be filtered or turned into errors) and the
``landlab_bedload_dns`` logger; nothing is printed.

Examples
--------
>>> import warnings
>>> with warnings.catch_warnings(record=True) as caught:
...     warnings.simplefilter("always")
...     warn(FloorWarning, "grain 3 reached the floor")
>>> caught[0].category.__name__, str(caught[0].message)
('FloorWarning', 'grain 3 reached the floor')
"""

import logging
import warnings

logger = logging.getLogger("landlab_bedload_dns")
logger.addHandler(logging.NullHandler())      # a library: the application decides what is shown


class BedloadWarning(UserWarning):
    """Base class of the package's warnings."""


class PatchSizeWarning(BedloadWarning):
    """A patch is small for its largest grain: periodic images of it interact."""


class FloorWarning(BedloadWarning):
    """Grains reached the floor of a patch: the mobile bed was eroded through to it."""


def warn(category, message):
    """Issue ``message`` as a warning of ``category`` and log it."""
    logger.warning(message)
    warnings.warn(message, category, stacklevel=3)
