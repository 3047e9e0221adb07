# A test driver for Cura's real GUI: it does what a user's clicks do, through the calls the
# buttons make, following the plan in $CONFORMAL_GUI_PLAN, and writes what happened to the
# plan's `result` file. Used by plugin/tests/test_cura_gui.py only.

import json
import math
import os
import sys
import time
import traceback

from PyQt5.QtCore import QTimer, QUrl

from UM.Application import Application
from UM.Extension import Extension
from UM.Logger import Logger
from UM.Math.Quaternion import Quaternion
from UM.Math.Vector import Vector
from UM.Message import Message
from UM.PluginRegistry import PluginRegistry
from UM.Scene.Iterator.DepthFirstIterator import DepthFirstIterator
from UM.Scene.SceneNode import SceneNode


class SaveDialog:
    """The Save dialog as the user fills it in: the plan's file, as G-code."""

    AnyFile = AcceptSave = DontConfirmOverwrite = DontUseNativeDialog = 0
    target = None

    def __init__(self, *args):
        self._filters, self._chosen = [], None

    def setNameFilters(self, filters):
        self._filters = filters

    def selectNameFilter(self, name):
        self._chosen = name

    def exec_(self):
        self._chosen = next(f for f in self._filters if f.startswith("G-code File"))
        return 1

    def selectedNameFilter(self):
        return self._chosen

    def selectedFiles(self):
        return [SaveDialog.target]

    def directory(self):
        folder = os.path.dirname(SaveDialog.target)
        return type("Folder", (), {"absolutePath": lambda self: folder})()

    def __getattr__(self, name):  # setWindowTitle, setFileMode, selectFile, ...: nothing to do.
        return lambda *args: None


class Driver(Extension):
    def __init__(self):
        super().__init__()
        with open(os.environ["CONFORMAL_GUI_PLAN"]) as f:
            self.plan = json.load(f)
        self.result = {"messages": []}
        self._timer = None
        self._states, self._written = [], []
        self._record_messages()
        Application.getInstance().mainWindowChanged.connect(self._start)

    def _record_messages(self):
        shown = Message.show
        messages = self.result["messages"]

        def show(message):
            messages.append({"title": message.getTitle(), "text": message.getText()})
            return shown(message)

        Message.show = show

    def _start(self):
        if self._timer is not None:
            return
        self._steps = getattr(self, "_" + self.plan["do"])()
        self._ready = lambda: True
        self._deadline = time.monotonic() + self.plan.get("timeout", 200)
        self._timer = QTimer()
        self._timer.timeout.connect(self._tick)
        self._timer.start(200)

    def _tick(self):
        try:
            if time.monotonic() > self._deadline:
                raise TimeoutError("the GUI did not get there in time")
            if self._ready():
                self._ready = next(self._steps)
        except StopIteration:
            self._finish()
        except Exception:
            self.result["error"] = traceback.format_exc()
            self._finish()

    def _finish(self):
        self._timer.stop()
        # Whole or not at all: the test reads it as soon as it is there.
        partial = self.plan["result"] + ".partial"
        with open(partial, "w") as f:
            json.dump(self.result, f, indent=1)
        os.replace(partial, self.plan["result"])
        Application.getInstance().closeApplication()

    def _install(self):
        """Drag and drop of the package file onto the window."""
        app = Application.getInstance()
        self.result["installed"] = app.installPackageViaDragAndDrop(QUrl.fromLocalFile(self.plan["package"]).toString())
        yield lambda: True

    def _slice(self, backend):
        """The Slice button, once the settings' own change notices have settled: a change that
        lands during a slice stops it (then the button is pressed again)."""
        for _ in range(5):
            settle = time.monotonic() + 1.0
            yield lambda: time.monotonic() > settle
            self._states = []
            backend.forceSlice()
            yield lambda: 3 in self._states or 1 in self._states[1:]  # Done, or NotStarted again
            if 3 in self._states:
                return
        raise RuntimeError("the slice was stopped five times")

    # Uranium's signals hold their slots weakly: bound methods of the driver, which lives on.
    def _on_state(self, state):
        self._states.append(state)

    def _on_written(self, device):
        self._written.append(device)

    def _models(self):
        root = Application.getInstance().getController().getScene().getRoot()
        return [n for n in DepthFirstIterator(root) if n.callDecoration("isSliceable") and n.getMeshData()]

    def _print(self):
        """Add the printer, open the part, move and turn it, then for each save: set the post-processing
        scripts as the dialog does, slice, save as G-code; then open the last file saved."""
        app = Application.getInstance()
        registry = PluginRegistry.getInstance()
        self.result["active_plugins"] = sorted(registry.getActivePlugins())
        post = registry.getPluginObject("PostProcessingPlugin")
        self.result["scripts"] = post.loadedScriptList
        app.getMachineManager().addMachine(self.plan["machine"])
        yield lambda: app.getGlobalContainerStack() is not None
        app.readLocalFile(QUrl.fromLocalFile(self.plan["stl"]))
        yield lambda: len(self._models()) == 1
        node = self._models()[0]
        # Cura's frame is y-up: a turn about the bed's Z is one about Y; bed +Y is −Z.
        node.rotate(Quaternion.fromAngleAxis(math.radians(self.plan["turn_deg"]), Vector.Unit_Y), SceneNode.TransformSpace.World)
        dx, dy = self.plan["move"]
        position = node.getPosition()
        node.setPosition(Vector(position.x + dx, position.y, position.z - dy))
        backend = app.getBackend()
        backend.backendStateChange.connect(self._on_state)
        self.result["saves"] = []
        for save in self.plan["saves"]:
            while post._script_list:
                post.removeScriptByIndex(0)
            for key, settings in save["scripts"]:
                post.addScriptToList(key)
                for name, value in settings.items():
                    post._script_list[-1]._instance.setProperty(name, "value", str(value))
            post.writeScriptsToStack()
            yield from self._slice(backend)
            device = app.getOutputDeviceManager().getOutputDevice("local_file")
            self._written = []
            device.writeFinished.connect(self._on_written)
            sys.modules[type(device).__module__].QFileDialog = SaveDialog
            SaveDialog.target = save["out"]
            # What the Save button calls.
            from UM.Qt.Bindings.OutputDeviceManagerProxy import OutputDeviceManagerProxy
            self._proxy = OutputDeviceManagerProxy()
            self._proxy.requestWriteToDevice("local_file", "part", {"filter_by_machine": True,
                                                                    "preferred_mimetypes": "text/x-gcode"})
            yield lambda: self._written
            device.writeFinished.disconnect(self._on_written)
            self.result["saves"].append({"out": save["out"], "messages": len(self.result["messages"])})
        # File ▸ Open of the file just saved, read by Cura's own G-code reader.
        if self.plan.get("open"):
            app.readLocalFile(QUrl.fromLocalFile(self.plan["open"]))
            layered = lambda: [n for n in DepthFirstIterator(app.getController().getScene().getRoot())
                               if n.callDecoration("getLayerData")]
            yield lambda: layered()
            data = layered()[0].callDecoration("getLayerData")
            # Each layer's extruded height range (Cura's y is up; types 8 and 9 are travels).
            layers = {}
            for number in data.getLayers():
                heights = [float(h) for polygon in data.getLayer(number).polygons
                           for i, kind in enumerate(polygon.types.flatten()) if kind not in (8, 9)
                           for h in (polygon.data[i][1], polygon.data[i + 1][1])]
                layers[number] = [min(heights), max(heights)] if heights else None
            self.result["opened_layers"] = layers
        yield lambda: True


def getMetaData():
    return {}


def register(app):
    if not os.environ.get("CONFORMAL_GUI_PLAN"):
        return {}
    return {"extension": Driver()}
