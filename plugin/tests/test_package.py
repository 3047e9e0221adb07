"""The Cura package plugin/build-package makes: its layout as Cura's package manager reads it, and
the script inside it finding the program it brings, with nothing on the PATH.

(tests/test_cura_gui.py installs it in the real Cura.)"""

import json
import os
import shutil
import stat
import subprocess
import tempfile
import unittest
import zipfile

import cura_harness
from cura_harness import REPO

SADDLE_STL = os.path.join(REPO, "examples", "saddle.stl")


def package():
    return cura_harness.built_package()


def unpack(into):
    """As Cura's package manager unpacks it: zipfile's extract, which drops the Unix modes."""
    with zipfile.ZipFile(package()) as archive:
        for name in archive.namelist():
            archive.extract(name, into)
    return os.path.join(into, "files", "plugins", "ConformalPrinting")


class Package(unittest.TestCase):
    def test_build_package_prints_the_package_it_made(self):
        path = package()
        self.assertTrue(path.endswith(".curapackage") and os.path.isfile(path), path)

    def test_cura_reads_its_package_json_and_finds_a_plugin(self):
        with zipfile.ZipFile(package()) as archive:
            names = archive.namelist()
            # Cura takes the first entry whose name ends in package.json.
            self.assertEqual([n for n in names if n.endswith("package.json")], ["package.json"])
            info = json.loads(archive.read("package.json"))
            plugin = json.loads(archive.read("files/plugins/ConformalPrinting/plugin.json"))
        self.assertEqual((info["package_id"], info["package_type"]), ("ConformalPrinting", "plugin"))
        # Cura 4.13 is SDK 7.9.0, every Cura 5 is 8.x: a plugin loads where a listed version has
        # the application's major and no higher a minor.
        self.assertEqual(plugin["supported_sdk_versions"], ["7.9.0", "8.0.0"])
        self.assertNotEqual(plugin["version"], "@VERSION@")
        for name in ("__init__.py", "resources/scripts/ConformalPattern.py", "bin/linux-x86_64/conformal"):
            self.assertIn("files/plugins/ConformalPrinting/" + name, names)
        # The plugin folder is not named as the script: Cura would skip the script.
        self.assertNotIn("files/plugins/ConformalPattern/", names)

    def test_the_program_inside_is_stripped_and_runs(self):
        with tempfile.TemporaryDirectory() as folder:
            program = os.path.join(unpack(folder), "bin", "linux-x86_64", "conformal")
            symbols = subprocess.run(["readelf", "--syms", program], capture_output=True, text=True).stdout
            self.assertNotIn(".symtab", symbols)
            os.chmod(program, 0o755)
            done = subprocess.run([program, "--version"], capture_output=True, text=True)
            self.assertEqual(done.returncode, 0, done.stderr)
            self.assertTrue(done.stdout.startswith("conformal "), done.stdout)


class ScriptInThePackage(unittest.TestCase):
    """The script as the package installs it, in Cura's Script class."""

    def setUp(self):
        self.app = cura_harness.application()
        self.folder = tempfile.mkdtemp()
        self.plugin = unpack(self.folder)
        self.saved_path = os.environ["PATH"]

    def tearDown(self):
        os.environ["PATH"] = self.saved_path
        shutil.rmtree(self.folder)

    def drape(self):
        with open(os.path.join(REPO, "examples", "saddle.gcode")) as f:
            data = cura_harness.cura_list(f.read())
        path = os.path.join(self.plugin, "resources", "scripts", "ConformalPattern.py")
        script = cura_harness.script({"mesh": SADDLE_STL, "pattern": "hilbert:order=3,size=10"}, path=path)
        return data, script.execute(list(data))

    def test_it_runs_the_program_it_came_with_and_nothing_on_the_path(self):
        program = os.path.join(self.plugin, "bin", "linux-x86_64", "conformal")
        self.assertFalse(os.stat(program).st_mode & stat.S_IXUSR, "unpacked as Cura unpacks: not runnable")
        # A conformal on the PATH that would fail: the package's own comes first.
        decoy = os.path.join(self.folder, "decoy")
        os.mkdir(decoy)
        with open(os.path.join(decoy, "conformal"), "w") as f:
            f.write("#!/bin/sh\necho decoy >&2\nexit 3\n")
        os.chmod(os.path.join(decoy, "conformal"), 0o755)
        os.environ["PATH"] = decoy
        data, result = self.drape()
        self.assertEqual(self.app.messages(), [])
        self.assertGreater(len(result), len(data))
        self.assertTrue(any(part.startswith(";LAYER:") and ";CONFORMAL:" in part for part in result))
        self.assertTrue(os.stat(program).st_mode & stat.S_IXUSR, "made runnable")

    def test_without_its_program_it_says_where_it_looked(self):
        os.remove(os.path.join(self.plugin, "bin", "linux-x86_64", "conformal"))
        os.environ["PATH"] = "/nonexistent"
        data, result = self.drape()
        self.assertEqual(result, data)
        [message] = self.app.messages()
        scripts = os.path.join(self.plugin, "resources", "scripts")
        for place in (os.path.join(self.plugin, "bin", "linux-x86_64", "conformal"), os.path.join(scripts, "conformal"),
                      "on the PATH (/nonexistent)"):
            self.assertIn(place, message)


if __name__ == "__main__":
    unittest.main()
