"""What of Cura 5.x the script and the package plugin depend on, checked against Cura 5's own API.

Cura 5 is not packaged here. What differs from Cura 4.13, where the other tests run them:
- PyQt6 instead of PyQt5: the script and the plugin import neither.
- Python 3.10 and later (Cura 4.13's own builds carried 3.8): both parse as Python 3.8.
- Uranium 5's classes: every Uranium name they import, every Uranium method they call, and the
  keywords of the one constructor they call (Message), are checked against URANIUM_5 below: the
  signatures as they stand in github.com/Ultimaker/Uranium at commit dfc0cf50192f (June 2026,
  the 5.x line), read there.
- Cura 5's plugin loader: a plugin loads where one of its supported_sdk_versions has the
  application's major version and no higher a minor (UM.PluginRegistry.isPluginApiVersionCompatible,
  the same in Uranium 5); Cura 5.0 to 5.x are SDK 8.0.0 to 8.x.
- The Script base class: getSettingValueByKey, the one method of it the script calls, is in the
  newer Script.py (the one with `initialize()` and ContainerFormatError) as in 4.13's.
Not checked: Cura 5's PostProcessingPlugin.py itself, how it finds and loads scripts. Cura's
repository (539 MB) is beyond what this machine can fetch; the harness and the GUI test run
4.13's, which looks in a `scripts` folder of every resource path.
"""

import ast
import inspect
import json
import os
import types
import unittest

from cura_harness import REPO

SCRIPT = os.path.join(REPO, "plugin", "ConformalPattern.py")
PLUGIN = os.path.join(REPO, "plugin", "package", "__init__.py")
PLUGIN_JSON = os.path.join(REPO, "plugin", "package", "plugin.json")

# Uranium 5 (Ultimaker/Uranium @ dfc0cf50192f): module → the names it defines that these files use.
URANIUM_5_MODULES = {
    "UM.Application": {"Application"},
    "UM.Logger": {"Logger"},
    "UM.Message": {"Message"},
    "UM.Resources": {"Resources"},
    "UM.Extension": {"Extension"},
    "UM.Scene.Iterator.DepthFirstIterator": {"DepthFirstIterator"},
}
# The Uranium and Cura methods the script calls on the objects it is given, each where Uranium 5
# or Cura 5 defines it.
CURA_5_METHODS = {
    "getInstance": "UM/Application.py: Application.getInstance(cls, *args, **kwargs)",
    "getGlobalContainerStack": "UM/Application.py: Application.getGlobalContainerStack(self)",
    "getController": "UM/Application.py: Application.getController(self)",
    "getScene": "UM/Controller.py: Controller.getScene(self)",
    "getRoot": "UM/Scene/Scene.py: Scene.getRoot(self)",
    "getProperty": "UM/Settings/ContainerStack.py: ContainerStack.getProperty(self, key, property_name, context=None)",
    "callDecoration": "UM/Scene/SceneNode.py: SceneNode.callDecoration(self, function, *args, **kwargs)",
    "getMeshData": "UM/Scene/SceneNode.py: SceneNode.getMeshData(self)",
    "getWorldTransformation": "UM/Scene/SceneNode.py: SceneNode.getWorldTransformation(self, copy=True)",
    "getTransformed": "UM/Mesh/MeshData.py: MeshData.getTransformed(self, transformation)",
    "getVertices": "UM/Mesh/MeshData.py: MeshData.getVertices(self)",
    "getIndices": "UM/Mesh/MeshData.py: MeshData.getIndices(self)",
    "log": "UM/Logger.py: Logger.log(cls, log_type, message, *args, **kwargs)",
    "logException": "UM/Logger.py: Logger.logException(cls, log_type, message, *args)",
    "show": "UM/Message.py: Message.show(self)",
    "addSearchPath": "UM/Resources.py: Resources.addSearchPath(cls, path)",
    "getSettingValueByKey": "plugins/PostProcessingPlugin/Script.py: Script.getSettingValueByKey(self, key)",
}
# Uranium 5's Message(...) and its MessageType.
MESSAGE_5 = inspect.Signature([inspect.Parameter(name, inspect.Parameter.POSITIONAL_OR_KEYWORD, default=default)
                               for name, default in (("text", ""), ("lifetime", 30), ("dismissable", True),
                                                     ("progress", None), ("title", None), ("parent", None),
                                                     ("use_inactivity_timer", True), ("image_source", ""),
                                                     ("image_caption", ""), ("option_text", ""),
                                                     ("option_state", True), ("message_type", 1))])
MESSAGE_TYPES_5 = {"POSITIVE", "NEUTRAL", "WARNING", "ERROR"}
# What Python and the other libraries these files use bring: not Cura's to change.
NOT_CURAS = {"TemporaryDirectory", "abspath", "append", "chmod", "decode", "dirname", "encode", "format", "get",
             "isfile", "join", "ljust", "lower", "machine", "pack", "reshape", "run", "split", "splitlines",
             "startswith", "stat", "strip", "system", "which", "write"}


def tree(path):
    with open(path) as f:
        return ast.parse(f.read(), path, feature_version=(3, 8))


class AgainstCura5(unittest.TestCase):
    def test_they_import_no_qt(self):
        for path in (SCRIPT, PLUGIN):
            for node in ast.walk(tree(path)):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                    [node.module or ""] if isinstance(node, ast.ImportFrom) else []
                self.assertFalse([n for n in names if n.startswith(("PyQt", "PySide"))], path)

    def test_every_uranium_name_they_import_is_in_uranium_5(self):
        for path in (SCRIPT, PLUGIN):
            for node in ast.walk(tree(path)):
                if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("UM"):
                    self.assertIn(node.module, URANIUM_5_MODULES, path)
                    for alias in node.names:
                        self.assertIn(alias.name, URANIUM_5_MODULES[node.module], path)

    def test_every_method_they_call_is_cura_5s_or_pythons(self):
        own = set()
        called = set()
        for path in (SCRIPT, PLUGIN):
            for node in ast.walk(tree(path)):
                if isinstance(node, ast.FunctionDef):
                    own.add(node.name)
                elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
                    called.add(node.func.attr)
        unknown = called - own - NOT_CURAS - set(CURA_5_METHODS)
        self.assertEqual(unknown, set(), "calls not checked against Cura 5")

    def test_the_message_is_made_as_uranium_5_makes_it(self):
        calls = [node for node in ast.walk(tree(SCRIPT))
                 if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "Message"]
        self.assertEqual(len(calls), 1)
        [call] = calls
        MESSAGE_5.bind(*[None] * len(call.args), **{k.arg: None for k in call.keywords})
        kind = next(k.value for k in call.keywords if k.arg == "message_type")
        self.assertEqual((kind.value.value.id, kind.value.attr), ("Message", "MessageType"))
        self.assertIn(kind.attr, MESSAGE_TYPES_5)

    def test_the_plugin_loads_in_every_cura_5_and_in_4_13(self):
        from UM.PluginRegistry import PluginRegistry
        from UM.Version import Version
        with open(PLUGIN_JSON) as f:
            supported = [Version(v) for v in json.load(f)["supported_sdk_versions"]]
        for sdk in ["7.9.0"] + ["8.{}.0".format(minor) for minor in range(0, 13)]:
            application = types.SimpleNamespace(_api_version=Version(sdk))
            self.assertTrue(any(PluginRegistry.isPluginApiVersionCompatible(application, v) for v in supported), sdk)
        application = types.SimpleNamespace(_api_version=Version("9.0.0"))
        self.assertFalse(any(PluginRegistry.isPluginApiVersionCompatible(application, v) for v in supported))


if __name__ == "__main__":
    unittest.main()
