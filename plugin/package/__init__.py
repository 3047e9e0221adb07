# conformal's Cura plugin: it carries the Conformal pattern post-processing script and the
# conformal program the script runs (which the script makes runnable: Cura unpacks packages
# without their Unix modes), so that installing the package is the whole set-up.

import os

from UM.Extension import Extension
from UM.Resources import Resources


class ConformalPrinting(Extension):
    """Present so that Cura keeps the plugin loaded; the script does the work."""


def getMetaData():
    return {}


def register(app):
    # The Post Processing plugin looks for scripts in a `scripts` folder of every resource path
    # when the main window first appears: this one holds ConformalPattern.py.
    Resources.addSearchPath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "resources"))
    return {"extension": ConformalPrinting()}
