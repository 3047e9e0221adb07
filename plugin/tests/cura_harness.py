"""Runs ConformalPattern inside Cura's own post-processing machinery, without a GUI.

Debian's `cura` and `python3-uranium`, run by /usr/bin/python3. PostProcessingPlugin and its
scripts package are registered as bare packages, so its PyQt `__init__` does not run; the
Application is a small stand-in that answers the global stack's settings from a dict, holds a real
Uranium scene, and records the messages shown.
"""

import atexit
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
import types

CURA_PLUGIN = "/usr/lib/cura/plugins/PostProcessingPlugin"
HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))

import cura.CuraApplication  # noqa: F401  (first, or some scripts meet an import cycle)
import UM.Application
from UM.Scene.SceneNode import SceneNode
from UM.Settings.ContainerRegistry import ContainerRegistry
from UM.Settings import ContainerStack, InstanceContainer
from UM.VersionUpgradeManager import VersionUpgradeManager

# As CuraApplication registers them at start-up, before any script's settings are read.
from UM.Settings.SettingDefinition import SettingDefinition
from UM.Settings.Validator import Validator

SettingDefinition.addSettingType("extruder", None, str, Validator)

for name, path in (("PostProcessingPlugin", CURA_PLUGIN), ("PostProcessingPlugin.scripts", CURA_PLUGIN + "/scripts")):
    package = types.ModuleType(name)
    package.__path__ = [path]
    sys.modules[name] = package


class Stack:
    """A container stack answering from a dict; `extruders` holds each extruder's own dict."""

    def __init__(self, values):
        self.values = values
        extruders = values.get("extruders", [])
        shared = {k: v for k, v in values.items() if k != "extruders"}
        self.extruderList = [Stack(dict(shared, **e)) for e in extruders]

    def getProperty(self, key, prop):
        return self.values.get(key) if prop == "value" else None


class Signal:
    def __init__(self):
        self.emitted = []

    def emit(self, *args):
        self.emitted.append(args)


class Scene:
    def __init__(self):
        self.root = SceneNode()

    def getRoot(self):
        return self.root


class Controller:
    def __init__(self, scene):
        self.scene = scene

    def getScene(self):
        return self.scene


class App:
    """What the script and Uranium ask of Cura's application."""

    def __init__(self, values):
        self.stack = Stack(values)
        self.scene = Scene()
        self.showMessageSignal = Signal()

    def callLater(self, f, *args, **kwargs):
        f(*args, **kwargs)

    def getGlobalContainerStack(self):
        return self.stack

    def getController(self):
        return Controller(self.scene)

    def messages(self):
        return [args[0].getText() for args in self.showMessageSignal.emitted]


# An Ender-3 profile, as Cura's global stack would answer.
ENDER3 = {
    "machine_width": 235.0, "machine_depth": 235.0, "machine_center_is_zero": False,
    "line_width": 0.4, "material_diameter": 1.75, "layer_height_0": 0.2, "adhesion_type": "skirt",
}

_registry = None


def application(values=None):
    """A fresh stand-in application (and, once, Uranium's registries)."""
    global _registry
    app = App(dict(ENDER3, **(values or {})))
    UM.Application.Application._Application__instance = app
    if _registry is None:
        _registry = ContainerRegistry(app)
        VersionUpgradeManager(app)
        InstanceContainer.setContainerRegistry(_registry)
        ContainerStack.setContainerRegistry(_registry)
    return app


def load(module_name, path):
    spec = importlib.util.spec_from_file_location("PostProcessingPlugin.scripts." + module_name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def script(settings, cls="ConformalPattern", path=None):
    """An initialised script with `settings` set as a user would in the dialog."""
    module = load(cls, path or os.path.join(REPO, "plugin", cls + ".py"))
    instance = getattr(module, cls)()
    instance.initialize()
    for key, value in settings.items():
        instance._instance.setProperty(key, "value", str(value))
    return instance


def cura_list(text):
    """A CuraEngine file in the list shape Cura gives scripts: header, start code up to
    `;LAYER_COUNT:`, one element per `;LAYER:n` … `;TIME_ELAPSED:`, the final retraction, the end code."""
    lines = text.splitlines(keepends=True)
    start = next(i for i, l in enumerate(lines) if l.startswith(";Generated with Cura_SteamEngine"))
    first = next(i for i, l in enumerate(lines) if l.startswith(";LAYER:"))
    data = ["".join(lines[:start]), "".join(lines[start:first])]
    at = first
    while at < len(lines) and lines[at].startswith(";LAYER:"):
        end = next(i for i in range(at, len(lines)) if lines[i].startswith(";TIME_ELAPSED:"))
        data.append("".join(lines[at:end + 1]))
        at = end + 1
    data.append(lines[at])
    data.append("".join(lines[at + 1:]))
    assert "".join(data) == text
    return data


_package = {}


def built_package():
    """The Cura package as plugin/build-package makes it, built once per test run (in a folder
    removed when the run ends)."""
    if "path" not in _package:
        folder = tempfile.mkdtemp(prefix="conformal-package-")
        atexit.register(shutil.rmtree, folder, True)
        done = subprocess.run([os.path.join(REPO, "plugin", "build-package"), folder],
                              capture_output=True, text=True, check=True)
        _package["path"] = done.stdout.strip()
    return _package["path"]


def binary():
    return os.environ.get("CONFORMAL_BIN") or os.path.join(REPO, "target", "release", "conformal")


class _Signal:
    def connect(self, _):
        pass

    def emit(self, *_):
        pass


def gcode_reader(app):
    """Cura's own G-code reader (plugins/GCodeReader, what File ▸ Open uses for a .gcode), its
    Marlin parser, with the few things of Cura's application it asks for standing in."""
    for name, path in (("GCodeReader", "/usr/lib/cura/plugins/GCodeReader"),):
        package = types.ModuleType(name)
        package.__path__ = [path]
        sys.modules[name] = package
    from cura.Settings.ExtruderManager import ExtruderManager

    colour = types.SimpleNamespace(getRgbF=lambda: (0.5, 0.5, 0.5, 1.0))
    app.hideMessageSignal = app.globalContainerStackChanged = _Signal()
    app.getPreferences = lambda: types.SimpleNamespace(addPreference=lambda *_: None, getValue=lambda _: False)
    app.getMultiBuildPlateModel = lambda: types.SimpleNamespace(activeBuildPlate=0)
    app.getBackend = lambda: types.SimpleNamespace(backendStateChange=_Signal())
    app.getContainerRegistry = lambda: _registry
    app.getTheme = lambda: types.SimpleNamespace(getColor=lambda _: colour)
    extruders = types.SimpleNamespace(getActiveExtruderStacks=lambda: [],
                                      getExtruderStack=lambda n: types.SimpleNamespace(getId=lambda: "extruder %d" % n))
    ExtruderManager.getInstance = staticmethod(lambda: extruders)
    spec = importlib.util.spec_from_file_location("GCodeReader.MarlinFlavorParser",
                                                  "/usr/lib/cura/plugins/GCodeReader/MarlinFlavorParser.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module.MarlinFlavorParser()
