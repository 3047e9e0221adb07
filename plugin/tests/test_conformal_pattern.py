"""ConformalPattern inside Cura's real Script class, headless: what users get when they click Save.

Run from the repository with Debian's python: /usr/bin/python3 -m unittest discover -s plugin/tests
The binary is target/release/conformal (cargo builds it), or $CONFORMAL_BIN."""

import json
import math
import os
import stat
import struct
import subprocess
import tempfile
import unittest

import numpy

import cura_harness
from cura_harness import REPO

from UM.Math.Quaternion import Quaternion
from UM.Math.Vector import Vector
from UM.Mesh.MeshData import MeshData
from UM.Scene.SceneNode import SceneNode
from cura.Scene.SliceableObjectDecorator import SliceableObjectDecorator

SADDLE_GCODE = os.path.join(REPO, "examples", "saddle.gcode")
SADDLE_STL = os.path.join(REPO, "examples", "saddle.stl")


def saddle_data():
    with open(SADDLE_GCODE) as f:
        return cura_harness.cura_list(f.read())


def read_stl(path):
    """The saddle's triangles, as three corners each (binary or ASCII)."""
    with open(path, "rb") as f:
        raw = f.read()
    count = struct.unpack("<I", raw[80:84])[0]
    if len(raw) == 84 + 50 * count:
        return [struct.unpack("<12f", raw[84 + 50 * i:84 + 50 * i + 48])[3:] for i in range(count)]
    corners = [tuple(float(v) for v in line.split()[1:4]) for line in raw.decode().splitlines() if line.strip().startswith("vertex")]
    return [sum(corners[i:i + 3], ()) for i in range(0, len(corners), 3)]


def conformal(*args, stdin=None):
    return subprocess.run([cura_harness.binary(), *args], input=stdin, capture_output=True)


class ScriptInCura(unittest.TestCase):
    def setUp(self):
        self.app = cura_harness.application()

    def run_script(self, settings, data=None):
        data = saddle_data() if data is None else data
        original = list(data)
        result = cura_harness.script(settings).execute(data)
        return original, result

    def test_new_layers_come_back_as_layers_and_the_file_is_what_the_filter_writes(self):
        settings = {"binary": cura_harness.binary(), "mesh": SADDLE_STL, "pattern": "hilbert:order=3,size=20", "layers": 3}
        data, result = self.run_script(settings)
        self.assertEqual(len(result), len(data) + 3)
        new = result[len(data) - 2:len(data) + 1]
        self.assertEqual([e.splitlines()[0] for e in new], [";LAYER:68", ";LAYER:69", ";LAYER:70"])
        self.assertEqual(result[:len(data) - 2][2:], data[2:-2], "the mandrel's layers are untouched")
        self.assertEqual(result[-2:], data[-2:], "the final retraction and end code are untouched")
        # The joined list is exactly the filter's output for the same file and flags.
        direct = conformal("--mesh", SADDLE_STL, "--pattern", "hilbert:order=3,size=20", "--layers", "3",
                           "--direction", "0,0,-1", "--speed", "25.0", "--line-width", "0.4",
                           "--filament-diameter", "1.75", "--initial-layer-height", "0.2", stdin="".join(data).encode())
        self.assertEqual(direct.returncode, 0, direct.stderr)
        self.assertEqual("".join(result), direct.stdout.decode())
        self.assertEqual(self.app.messages(), [])

    def test_a_later_script_sees_the_new_layers_as_layers(self):
        settings = {"binary": cura_harness.binary(), "mesh": SADDLE_STL, "pattern": "hilbert:order=3,size=20", "layers": 2}
        _, draped = self.run_script(settings)
        pause = cura_harness.script({"pause_at": "layer_no", "pause_layer": 69, "pause_method": "marlin"},
                                    cls="PauseAtHeight", path=cura_harness.CURA_PLUGIN + "/scripts/PauseAtHeight.py")
        paused = pause.execute(list(draped))
        changed = [i for i, (a, b) in enumerate(zip(draped, paused)) if a != b]
        # Pausing at layer 69, the second new layer, PauseAtHeight must find it as an element of its own.
        self.assertEqual([draped[i].splitlines()[0] for i in changed], [";LAYER:69"])
        pause_at = paused[changed[0]].index("\nM0")
        self.assertLess(pause_at, paused[changed[0]].index(";LAYER:69"), "the pause comes before the layer")

    def test_processed_data_is_left_alone(self):
        settings = {"binary": cura_harness.binary(), "mesh": SADDLE_STL, "pattern": "hilbert:order=2"}
        data = saddle_data()
        data[0] = ";POSTPROCESSED\n" + data[0]
        original, result = self.run_script(settings, data)
        self.assertEqual(result, original)

    def assert_untouched_and_told(self, settings, reason):
        data, result = self.run_script(settings)
        self.assertEqual("".join(result).encode(), "".join(data).encode())
        self.assertEqual(result, data)
        messages = self.app.messages()
        self.assertEqual(len(messages), 1, messages)
        self.assertIn(reason, messages[0])
        self.assertIn("as Cura sliced it", messages[0])

    def test_a_missing_mesh_leaves_the_gcode_as_it_was(self):
        self.assert_untouched_and_told({"binary": cura_harness.binary(), "mesh": "/nowhere/part.stl"}, "/nowhere/part.stl does not exist")

    def test_a_missing_binary_leaves_the_gcode_as_it_was(self):
        self.assert_untouched_and_told({"binary": "/nowhere/conformal", "mesh": SADDLE_STL}, "/nowhere/conformal does not exist")

    def test_a_binary_off_the_path_is_said_so(self):
        os.environ["PATH"], saved = "/nonexistent", os.environ["PATH"]
        try:
            self.assert_untouched_and_told({"mesh": SADDLE_STL}, "nor on the PATH (/nonexistent)")
        finally:
            os.environ["PATH"] = saved

    def test_a_timeout_leaves_the_gcode_as_it_was(self):
        with tempfile.TemporaryDirectory() as folder:
            slow = os.path.join(folder, "conformal")
            with open(slow, "w") as f:
                f.write("#!/bin/sh\ncat > /dev/null\nsleep 30\n")
            os.chmod(slow, stat.S_IRWXU)
            self.assert_untouched_and_told({"binary": slow, "mesh": SADDLE_STL, "timeout": 1}, "longer than 1 s")

    def test_a_mismatched_mesh_leaves_the_gcode_as_it_was_with_conformals_reason(self):
        cube = os.path.join(REPO, "tests", "fixtures", "cube20.stl")
        self.assert_untouched_and_told({"binary": cura_harness.binary(), "mesh": cube}, "the mesh does not match the G-code")


class SceneExport(unittest.TestCase):
    """The build plate's models, exported for conformal, lie where CuraEngine slices them."""

    def setUp(self):
        self.app = cura_harness.application()

    def add_saddle(self, turn_degrees, move):
        # Cura reads an STL into its y-up world as (x, z, -y), centred on the node, which sits on the plate.
        corners = numpy.array(read_stl(SADDLE_STL), dtype=numpy.float32).reshape(-1, 3)
        low = corners[:, 2].min()
        world = numpy.column_stack([corners[:, 0], corners[:, 2] - low, -corners[:, 1]]).astype(numpy.float32)
        node = SceneNode(parent=self.app.scene.getRoot())
        node.setMeshData(MeshData(vertices=world))
        node.addDecorator(SliceableObjectDecorator())
        node.setOrientation(Quaternion.fromAngleAxis(math.radians(turn_degrees), Vector.Unit_Y))
        node.setPosition(Vector(*move))
        return node

    def test_a_moved_and_rotated_model_is_where_curaengine_slices_it(self):
        # tests/fixtures/saddle_turned.gcode: CuraEngine with the saddle turned 30° counter-clockwise
        # seen from above, and moved by mesh_position (15, -10): Cura's world x is G-code X, its z
        # is -Y, and a turn about +y by θ is the same turn about +Z.
        self.add_saddle(30, (15, 0, 10))
        module = cura_harness.load("ConformalPattern", os.path.join(REPO, "plugin", "ConformalPattern.py"))
        with tempfile.TemporaryDirectory() as folder:
            stl = os.path.join(folder, "scene.stl")
            self.assertEqual(module.write_scene_stl(stl), 2496)
            report = os.path.join(folder, "report.json")
            turned = os.path.join(REPO, "tests", "fixtures", "saddle_turned.gcode")
            done = conformal("inspect", turned, "--mesh", stl, "--report", report)
            self.assertEqual(done.returncode, 0, done.stderr.decode())
            with open(report) as f:
                r = json.load(f)
        # Detected from the slice's walls, the mesh needs no shift: it is in G-code coordinates.
        for axis in r["offset"]:
            self.assertAlmostEqual(axis, 0.0, delta=0.05)
        self.assertEqual(r["fit_misfit"], 0)
        self.assertGreater(r["fit_samples"], 1000)

    def test_the_unturned_export_does_not_fit_the_turned_slice(self):
        # The check above can fail: turned the other way, the saddle does not fit.
        self.add_saddle(-30, (15, 0, 10))
        module = cura_harness.load("ConformalPattern", os.path.join(REPO, "plugin", "ConformalPattern.py"))
        with tempfile.TemporaryDirectory() as folder:
            stl = os.path.join(folder, "scene.stl")
            module.write_scene_stl(stl)
            turned = os.path.join(REPO, "tests", "fixtures", "saddle_turned.gcode")
            done = conformal("inspect", turned, "--mesh", stl)
            self.assertEqual(done.returncode, 1)
            self.assertIn("does not match", done.stderr.decode())

    def test_the_script_drapes_over_the_plate_when_no_mesh_is_given(self):
        self.add_saddle(0, (0, 0, 0))
        result = cura_harness.script({"binary": cura_harness.binary(), "pattern": "hilbert:order=3,size=20"}).execute(saddle_data())
        self.assertEqual(self.app.messages(), [])
        self.assertEqual(len(result), len(saddle_data()) + 1)
        self.assertTrue(result[-3].startswith(";LAYER:68"))


if __name__ == "__main__":
    unittest.main()


DOME_SMALL = os.path.join(REPO, "tests", "fixtures", "dome_small.stl")


def crx_dome_data():
    """The small dome sliced by Debian's CuraEngine for the two-extruder Creality CR-X, in the list
    shape Cura gives scripts."""
    definitions = "/usr/share/cura/resources/definitions"
    with tempfile.TemporaryDirectory() as folder:
        out = os.path.join(folder, "crx.gcode")
        env = dict(os.environ, CURA_ENGINE_SEARCH_PATH=definitions + ":/usr/share/cura/resources/extruders")
        subprocess.run(["CuraEngine", "slice", "-j", definitions + "/creality_cr-x.def.json", "-o", out, "-l", DOME_SMALL],
                       env=env, check=True, capture_output=True)
        with open(out) as f:
            return cura_harness.cura_list(f.read())


class PatternInItsOwnMaterial(unittest.TestCase):
    def test_the_chosen_extruder_prints_the_pattern_at_its_own_temperature(self):
        extruders = [{"material_print_temperature": 210.0, "material_diameter": 1.75,
                      "machine_extruder_end_code": ";end of extruder {extruder_nr}", "material_standby_temperature": 165.0},
                     {"material_print_temperature": 240.0, "material_diameter": 2.85,
                      "machine_extruder_start_code": ";start of extruder {extruder_nr}\nG92 E0"}]
        self.app = cura_harness.application({"extruders": extruders})
        settings = {"binary": cura_harness.binary(), "mesh": DOME_SMALL, "pattern": "hilbert:order=3,size=8",
                    "own_extruder": True, "extruder_nr": 1}
        data = crx_dome_data()
        result = cura_harness.script(settings).execute(list(data))
        self.assertEqual(self.app.messages(), [])
        block = "".join(result[len(data) - 2:len(data) - 1])
        lines = block.splitlines()
        self.assertIn("T1", lines)
        self.assertIn("M109 T1 S240", lines)
        # The extruders' own codes and standby, from their stacks: a saved file would not have them.
        switch = lines.index("T1")
        self.assertEqual(lines[switch - 1], ";end of extruder 0")
        self.assertEqual(lines[switch + 1:switch + 3], [";start of extruder 1", "G92 E0"])
        self.assertIn("M104 T0 S165", lines)
        # Its E is for 2.85 mm filament: the same bead feeds (1.75/2.85)² of the 1.75 mm E.
        plain = cura_harness.script(dict(settings, own_extruder=False)).execute(list(data))
        def first_e_per_mm(text):
            x = y = z = e = None
            for line in text.splitlines():
                words = dict((w[0], float(w[1:])) for w in line.split(";")[0].split()[1:] if w[0] in "XYZE")
                if line.startswith("G1") and e is not None and "E" in words and "X" in words and words["E"] > e:
                    return (words["E"] - e) / math.dist((x, y, z), (words["X"], words["Y"], words["Z"]))
                if line.startswith(("G0", "G1")) and "X" in words:
                    x, y, z = words["X"], words["Y"], words.get("Z", z)
                if "E" in words:
                    e = words["E"]
                if line.startswith("G92"):
                    e = words.get("E", 0.0)
        ratio = first_e_per_mm(block) / first_e_per_mm("".join(plain[len(data) - 2:len(data) - 1]))
        self.assertAlmostEqual(ratio, (1.75 / 2.85) ** 2, places=3)

    def test_an_extruder_the_printer_lacks_leaves_the_gcode_as_it_was(self):
        self.app = cura_harness.application()
        settings = {"binary": cura_harness.binary(), "mesh": SADDLE_STL, "pattern": "hilbert:order=3,size=20",
                    "own_extruder": True, "extruder_nr": 1}
        data = saddle_data()
        self.assertEqual(cura_harness.script(settings).execute(list(data)), data)
        self.assertEqual(len(self.app.messages()), 1)
        self.assertIn("no extruder 2", self.app.messages()[0])


class CombinedFileOpensInCura(unittest.TestCase):
    def test_a_two_tool_griffin_file_reads_back_in_curas_gcode_reader(self):
        definitions = "/usr/share/cura/resources/definitions"
        with tempfile.TemporaryDirectory() as folder:
            sliced, combined = os.path.join(folder, "s5.gcode"), os.path.join(folder, "combined.gcode")
            env = dict(os.environ, CURA_ENGINE_SEARCH_PATH=definitions + ":/usr/share/cura/resources/extruders")
            subprocess.run(["CuraEngine", "slice", "-j", definitions + "/ultimaker_s5.def.json", "-s", "layer_height=0.2",
                            "-o", sliced, "-l", DOME_SMALL], env=env, check=True, capture_output=True)
            done = conformal("--mesh", DOME_SMALL, "--pattern", "hilbert:order=3,size=8", "--tool", "1",
                             "--tool-temp", "225", "--layer-height", "0.2", sliced, "-o", combined)
            self.assertEqual(done.returncode, 0, done.stderr)
            app = cura_harness.application({"extruders": [{"material_diameter": 2.85}] * 2, "machine_width": 330.0,
                                            "machine_depth": 240.0})
            layers = {}
            for name in (sliced, combined):
                with open(name) as f:
                    node = cura_harness.gcode_reader(app).processGCodeStream(f.read(), name)
                layers[name] = node.callDecoration("getLayerData")
        before, after = layers[sliced], layers[combined]
        self.assertEqual(len(after.getLayers()), len(before.getLayers()) + 1)
        new = after.getLayer(max(after.getLayers()))
        # The new layer's extrusions are T1's, the mandrel's T0's, as Cura draws them (a prime in
        # place, which Cura counts as an extrusion, draws nothing).
        def draws(polygon):
            points, types = polygon.data, polygon.types.flatten()
            return any(t not in (8, 9) and numpy.linalg.norm(points[i + 1] - points[i]) > 0
                       for i, t in enumerate(types))
        extruding = [p for p in new.polygons if draws(p)]
        self.assertTrue(extruding and all(p.extruder == 1 for p in extruding), [p.extruder for p in new.polygons])
        for number in before.getLayers():
            self.assertEqual({p.extruder for p in after.getLayer(number).polygons}, {0})
