"""The package in the real Cura 4.13 GUI, as a new user meets it: dropped on the window into a fresh
user folder, Cura restarted, a part loaded, moved and turned, sliced and saved, then the saved file
opened again; with no conformal anywhere on the PATH.

Cura runs offscreen with an Xvfb for OpenGL (without one it stops at its "Failed to probe OpenGL"
box). gui/ConformalGuiDriver, a plugin in the same user folder, makes the calls the buttons make and
writes down what Cura did and showed."""

import json
import os
import shutil
import subprocess
import tempfile
import time
import unittest

import cura_harness
from cura_harness import REPO

SADDLE_STL = os.path.join(REPO, "examples", "saddle.stl")
DRIVER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "gui", "ConformalGuiDriver")
# The PATH of a Cura started from the desktop menu: no ~/.cargo/bin, no target/release.
DESKTOP_PATH = "/usr/bin:/bin"


class Xvfb:
    """An X server for Cura's OpenGL only; it picks a free display and says which."""

    def __enter__(self):
        read, write = os.pipe()
        self.server = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", "1600x1000x24", "-nolisten", "tcp"],
                                       pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(write)
        with os.fdopen(read) as told:
            self.display = ":" + told.readline().strip()
        return self

    def __exit__(self, *_):
        self.server.terminate()
        self.server.wait()


def gcode_moves(text):
    """(layer, z, extrudes) of each G0/G1 with a move, in absolute coordinates, by `;LAYER:` number."""
    layer, z, e, moves = None, 0.0, 0.0, []
    for line in text.splitlines():
        if line.startswith(";LAYER:"):
            layer = int(line[7:])
        code = line.split(";")[0].split()
        if not code or code[0] not in ("G0", "G1"):
            continue
        words = {w[0]: float(w[1:]) for w in code[1:]}
        z = words.get("Z", z)
        extrudes = "E" in words and words["E"] > e and ("X" in words or "Y" in words)
        e = words.get("E", e)
        moves.append((layer, z, extrudes))
    return moves


class InstallSliceSave(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.folder = tempfile.mkdtemp(prefix="conformal-cura-gui-")
        cls.home = os.path.join(cls.folder, "home")
        plugins = os.path.join(cls.home, ".local", "share", "cura", "4.13", "plugins")
        os.makedirs(plugins)
        shutil.copytree(DRIVER, os.path.join(plugins, "ConformalGuiDriver"))
        cls.out = {name: os.path.join(cls.folder, name + ".gcode") for name in ("plain", "failed", "pattern")}
        with Xvfb() as x:
            cls.installed = cls.launch(x, {"do": "install", "package": cura_harness.built_package()})
            cls.printed = cls.launch(x, {
                "do": "print", "machine": "creality_ender3", "stl": SADDLE_STL, "turn_deg": 30, "move": [20, -10],
                "saves": [
                    {"scripts": [], "out": cls.out["plain"]},
                    {"scripts": [["ConformalPattern", {"pattern": "hilbert:order=3,size=10,center=20,20"}]],
                     "out": cls.out["failed"]},
                    {"scripts": [["ConformalPattern", {"pattern": "hilbert:order=3,size=16", "layers": 2}]],
                     "out": cls.out["pattern"]},
                ],
                "open": cls.out["pattern"]})
        cls.text = {}
        for name, path in cls.out.items():
            with open(path) as f:
                cls.text[name] = f.read()

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.folder)

    @classmethod
    def launch(cls, x, plan):
        """Cura with the plan, as a user starts it; again if it dies at start-up, as it sometimes
        does in pyserial's import (USBPrinting). Once the driver has written its result, Cura's
        own shutdown gets 20 s and is then ended: it sometimes never returns."""
        plan = dict(plan, result=os.path.join(cls.folder, plan["do"] + ".json"))
        with open(os.path.join(cls.folder, "plan.json"), "w") as f:
            json.dump(plan, f)
        env = {"HOME": cls.home, "DISPLAY": x.display, "QT_QPA_PLATFORM": "offscreen", "LANG": "C.UTF-8",
               "PATH": DESKTOP_PATH, "CONFORMAL_GUI_PLAN": os.path.join(cls.folder, "plan.json")}
        log = os.path.join(cls.folder, plan["do"] + ".log")
        for attempt in range(3):
            with open(log, "wb") as out:
                cura = subprocess.Popen(["/usr/bin/cura"], env=env, stdout=out, stderr=subprocess.STDOUT)
                deadline = time.monotonic() + 180
                while cura.poll() is None and not os.path.exists(plan["result"]) and time.monotonic() < deadline:
                    time.sleep(0.2)
                try:
                    cura.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    cura.kill()
                    cura.wait()
            if os.path.exists(plan["result"]):
                with open(plan["result"]) as f:
                    result = json.load(f)
                if result.get("error"):
                    raise AssertionError("the GUI driver failed:\n" + result["error"])
                return result
        with open(log, "rb") as f:
            tail = f.read()[-3000:].decode(errors="replace")
        raise AssertionError("Cura ended ({}) without a result:\n{}".format(cura.returncode, tail))

    def test_the_package_installs_through_curas_own_install_from_file(self):
        self.assertEqual(shutil.which("conformal", path=DESKTOP_PATH), None, "conformal is on the desktop's PATH")
        self.assertEqual(self.installed["installed"], "ConformalPrinting")
        # After the restart: Cura unpacked it into the user's plugins, loaded it, and its script
        # is in the Post Processing plugin's list, from the package's own folder.
        self.assertIn("ConformalPrinting", self.printed["active_plugins"])
        self.assertIn("ConformalPattern", self.printed["scripts"])
        scripts = os.path.join(self.home, ".local", "share", "cura", "4.13", "scripts")
        self.assertFalse(os.path.exists(os.path.join(scripts, "ConformalPattern.py")), "nothing copied into scripts/")

    def test_a_slice_and_save_of_the_moved_and_turned_part_has_the_pattern(self):
        plain, pattern = self.text["plain"], self.text["pattern"]
        self.assertIn(";CONFORMAL: 2 layer(s) of hilbert:order=3,size=16", pattern)
        count = lambda text: int(text.split(";LAYER_COUNT:")[1].split()[0])
        layers = count(plain)
        self.assertEqual(count(pattern), layers + 2)
        self.assertEqual(pattern.count("\n;LAYER:"), plain.count("\n;LAYER:") + 2)
        # The draped layers sit on the part as Cura placed it: over its top, under the saddle's
        # highest point plus two layers.
        block = [m for m in gcode_moves(pattern) if m[0] is not None and m[0] >= layers and m[2]]
        top = max(m[1] for m in gcode_moves(plain) if m[2])
        self.assertTrue(block and all(0.2 < z <= top + 0.4 + 1e-9 for _, z, _ in block), (top, block[:3]))
        self.assertEqual([m for m in self.printed["messages"] if "Conformal" in (m["title"] or "")][1:], [],
                         "one message, for the failing save")

    def test_a_failing_save_is_curas_gcode_as_it_was_with_a_message(self):
        # What Cura saves with no script, but for the mark Cura's Post Processing plugin adds.
        header_end = self.text["plain"].index(";Generated with Cura_SteamEngine")
        expected = self.text["plain"][:header_end] + ";POSTPROCESSED\n" + self.text["plain"][header_end:]
        self.assertTrue(self.text["failed"] == expected, "the failed save differs from Cura's own G-code")
        told = [m for m in self.printed["messages"] if m["title"] == "Conformal pattern not added"]
        self.assertEqual(len(told), 1, self.printed["messages"])
        for words in ("misses the mandrel", "in bed coordinates", "as Cura sliced it"):
            self.assertIn(words, told[0]["text"])

    def test_the_saved_file_opens_in_cura_with_its_new_layers(self):
        # File ▸ Open of the saved file: Cura's own G-code reader (its FlavorParser).
        opened = {int(k): v for k, v in self.printed["opened_layers"].items()}
        plain_layers = self.text["plain"].count("\n;LAYER:")
        self.assertEqual(len(opened), plain_layers + 2)
        for layer in (plain_layers, plain_layers + 1):
            heights = [z for n, z, extrudes in gcode_moves(self.text["pattern"]) if n == layer and extrudes]
            low, high = opened[layer]
            self.assertAlmostEqual(low, min(heights), delta=0.01)
            self.assertAlmostEqual(high, max(heights), delta=0.01)
            self.assertGreater(high - low, 1.0, "a draped layer spans heights")


if __name__ == "__main__":
    unittest.main()
