# conformal: drape a pattern over the printed part, as extra non-planar layers.
# A post-processing script for Cura 4.13 and 5.x; it runs the `conformal` binary.
# Released under the same terms as conformal.

import os
import platform
import shlex
import shutil
import stat
import struct
import subprocess
import sys
import tempfile
from typing import List, Optional, Tuple

from ..Script import Script

from UM.Application import Application
from UM.Logger import Logger


class ConformalPattern(Script):
    """Appends conformal pattern layers to Cura's G-code by running `conformal` on it.

    The G-code goes to the binary on stdin and the combined file comes back on stdout; it is then
    cut back into Cura's list shape (header, start code, one element per layer, end code) so the
    scripts after this one see the new layers as layers. On any failure the data is handed back
    unchanged and the user is told why.
    """

    def getSettingDataString(self) -> str:
        return """{
            "name": "Conformal pattern",
            "key": "ConformalPattern",
            "metadata": {},
            "version": 2,
            "settings":
            {
                "pattern":
                {
                    "label": "Pattern",
                    "description": "What to drape over the part, as NAME:key=value,... for example hilbert:order=4,size=20, hexagonal:cell=4 or svg:file=/path/track.svg. `conformal patterns` lists them all.",
                    "type": "str",
                    "default_value": "hilbert:order=4"
                },
                "layers":
                {
                    "label": "Layers",
                    "description": "How many conformal layers to print on the part, each one layer height above the last.",
                    "type": "int",
                    "default_value": 1,
                    "minimum_value": "1",
                    "maximum_value": "1000",
                    "maximum_value_warning": "10"
                },
                "direction":
                {
                    "label": "Direction",
                    "description": "The projection direction X,Y,Z: each point of the pattern lands on the first surface a ray along it meets. 0,0,-1 drapes straight down.",
                    "type": "str",
                    "default_value": "0,0,-1"
                },
                "line_width":
                {
                    "label": "Line Width",
                    "description": "Width of the pattern's lines. 0 takes the profile's line width.",
                    "unit": "mm",
                    "type": "float",
                    "default_value": 0,
                    "minimum_value": "0",
                    "maximum_value_warning": "2"
                },
                "speed":
                {
                    "label": "Print Speed",
                    "description": "How fast the pattern is printed.",
                    "unit": "mm/s",
                    "type": "float",
                    "default_value": 25,
                    "minimum_value": "1",
                    "maximum_value_warning": "150"
                },
                "mesh":
                {
                    "label": "Mesh",
                    "description": "The STL the part was sliced from. Leave empty to use the models on the build plate as placed, moved, rotated and scaled.",
                    "type": "str",
                    "default_value": ""
                },
                "binary":
                {
                    "label": "Conformal Program",
                    "description": "Where the conformal program is. Leave empty to use the one the Conformal Printing package brings, else one beside this script, else one on the PATH.",
                    "type": "str",
                    "default_value": ""
                },
                "extra_args":
                {
                    "label": "Extra Arguments",
                    "description": "More command-line options, passed as they are (for example --layer-strategy rotate=90 --max-segment 0.25).",
                    "type": "str",
                    "default_value": ""
                },
                "own_extruder":
                {
                    "label": "Pattern in Its Own Material",
                    "description": "Print the pattern with another extruder than the one the part ends with: a second material over the first.",
                    "type": "bool",
                    "default_value": false
                },
                "extruder_nr":
                {
                    "label": "Extruder",
                    "description": "The extruder that prints the pattern, at that extruder's print temperature and with its filament.",
                    "type": "extruder",
                    "default_value": "0",
                    "enabled": "own_extruder"
                },
                "timeout":
                {
                    "label": "Time Limit",
                    "description": "Give up, and leave the G-code as Cura made it, after this long.",
                    "unit": "s",
                    "type": "int",
                    "default_value": 120,
                    "minimum_value": "1",
                    "maximum_value_warning": "600"
                }
            }
        }"""

    def execute(self, data: List[str]) -> List[str]:
        if data and ";POSTPROCESSED" in data[0]:
            return data  # Cura hands already-processed G-code to scripts again when re-saving.
        try:
            return self._drape(data)
        except ConformalError as error:
            self._tell(str(error))
        except Exception as error:  # Never cost the user their G-code.
            Logger.logException("e", "Conformal pattern failed")
            self._tell("Conformal pattern failed unexpectedly: {}".format(error))
        return data

    def _drape(self, data: List[str]) -> List[str]:
        binary = self._binary()
        pattern = (self.getSettingValueByKey("pattern") or "").strip()
        if not pattern:
            raise ConformalError("No pattern is set: give one, for example hilbert:order=4.")
        command = [binary, "--pattern", pattern,
                   "--layers", str(self.getSettingValueByKey("layers")),
                   "--direction", str(self.getSettingValueByKey("direction")),
                   "--speed", str(self.getSettingValueByKey("speed"))]
        command += self._print_settings()
        with tempfile.TemporaryDirectory(prefix="conformal-") as folder:
            mesh = (self.getSettingValueByKey("mesh") or "").strip()
            if mesh:
                if not os.path.isfile(mesh):
                    raise ConformalError("The mesh {} does not exist.".format(mesh))
                command += ["--mesh", mesh]
            else:
                stl = os.path.join(folder, "scene.stl")
                triangles = write_scene_stl(stl)
                if triangles == 0:
                    raise ConformalError("There is no model on the build plate to drape the pattern over.")
                command += ["--mesh", stl] + self._scene_offset()
            command += shlex.split(self.getSettingValueByKey("extra_args") or "")
            combined = self._run(command, "".join(data))
        return resplit(data, combined)

    def _binary(self) -> str:
        given = (self.getSettingValueByKey("binary") or "").strip()
        if given:
            if not os.path.isfile(given):
                raise ConformalError("The conformal program {} does not exist.".format(given))
            return given
        looked = []
        for place in program_places(os.path.dirname(os.path.abspath(__file__))):
            if os.path.isfile(place):
                make_runnable(place)
                return place
            looked.append(place)
        found = shutil.which(PROGRAM)
        if found:
            return found
        raise ConformalError("The conformal program was not found: not at {}, nor on the PATH ({}). Install the "
                             "Conformal Printing package, or give the program's path in the script's Conformal "
                             "Program setting.".format(" nor ".join(looked), os.environ.get("PATH", "")))

    def _print_settings(self) -> List[str]:
        """The profile's values the G-code itself does not carry (Cura adds its settings only when saving).
        With its own extruder, the pattern takes that extruder's filament and print temperature."""
        args = []
        stack = Application.getInstance().getGlobalContainerStack()
        material = stack
        if self.getSettingValueByKey("own_extruder"):
            tool = int(self.getSettingValueByKey("extruder_nr") or 0)
            extruders = list(getattr(stack, "extruderList", None) or [])
            if tool >= len(extruders):
                raise ConformalError("This printer has no extruder {} (it has {}).".format(tool + 1, len(extruders) or 1))
            material = extruders[tool]
            args += ["--tool", str(tool)]
        width = self.getSettingValueByKey("line_width") or (stack.getProperty("line_width", "value") if stack else None)
        for flag, value in (("--line-width", width),
                            ("--filament-diameter", material.getProperty("material_diameter", "value") if material else None),
                            ("--initial-layer-height", stack.getProperty("layer_height_0", "value") if stack else None)):
            if isinstance(value, (int, float)) and value > 0:
                args += [flag, repr(float(value))]
        if material is not stack:
            temperature = material.getProperty("material_print_temperature", "value")
            if isinstance(temperature, (int, float)) and temperature > 0:
                args += ["--tool-temp", repr(float(temperature))]
            # What a switch needs of each extruder: the G-code keeps only settings changed from
            # the machine's definition, and none while the script runs.
            for position, extruder in enumerate(extruders):
                for key in EXTRUDER_SWITCH_SETTINGS:
                    value = extruder.getProperty(key, "value")
                    if value is not None and value != "":
                        args += ["--extruder-setting", "{}:{}={}".format(position, key, value)]
        return args

    def _scene_offset(self) -> List[str]:
        """The exported mesh is in G-code coordinates already, except for a raft's lift, which conformal finds."""
        stack = Application.getInstance().getGlobalContainerStack()
        if stack is not None and stack.getProperty("adhesion_type", "value") == "raft":
            return []
        return ["--offset", "0,0,0"]

    def _run(self, command: List[str], gcode: str) -> str:
        timeout = int(self.getSettingValueByKey("timeout") or 120)
        Logger.log("d", "Conformal pattern runs %s", command)
        try:
            done = subprocess.run(command, input=gcode.encode("utf-8"), stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, timeout=timeout,
                                  creationflags=getattr(subprocess, "CREATE_NO_WINDOW", 0))
        except subprocess.TimeoutExpired:
            raise ConformalError("conformal took longer than {} s and was stopped.".format(timeout))
        except OSError as error:
            raise ConformalError("conformal could not be started: {}".format(error))
        if done.returncode != 0:
            why = done.stderr.decode("utf-8", "replace").strip() or "exit status {}".format(done.returncode)
            raise ConformalError(why)
        return done.stdout.decode("utf-8")

    def _tell(self, why: str) -> None:
        Logger.log("w", "Conformal pattern: %s", why)
        try:
            from UM.Message import Message
            Message(why + "\nThe G-code is as Cura sliced it, without the pattern.",
                    title="Conformal pattern not added", message_type=Message.MessageType.WARNING).show()
        except Exception:
            Logger.logException("w", "Could not show the conformal pattern's message")


PROGRAM = "conformal.exe" if sys.platform == "win32" else "conformal"


def platform_folder() -> str:
    """The package's folder for this system's program: linux-x86_64, windows-x86_64, macos-aarch64, ..."""
    system = platform.system().lower()
    system = {"darwin": "macos"}.get(system, system)
    machine = platform.machine().lower()
    machine = {"amd64": "x86_64", "x64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    return system + "-" + machine


def program_places(here: str) -> List[str]:
    """Where the program may be, in the order looked: in the package this script came in (its
    resources/scripts/ beside bin/), then beside the script."""
    package = os.path.dirname(os.path.dirname(here))
    return [os.path.join(package, "bin", platform_folder(), PROGRAM), os.path.join(here, PROGRAM)]


def make_runnable(path: str) -> None:
    """Cura unpacks packages without their Unix modes."""
    mode = os.stat(path).st_mode
    if os.name == "posix" and not mode & stat.S_IXUSR:
        os.chmod(path, mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)


# Each extruder's settings that a switch to the pattern's extruder reads.
EXTRUDER_SWITCH_SETTINGS = ("machine_extruder_start_code", "machine_extruder_end_code", "material_print_temperature",
                            "material_standby_temperature", "switch_extruder_retraction_amount",
                            "switch_extruder_retraction_speeds", "switch_extruder_extra_prime_amount",
                            "machine_nozzle_offset_x", "machine_nozzle_offset_y",
                            "machine_use_extruder_offset_to_offset_coords", "retraction_amount",
                            "retraction_retract_speed", "material_diameter", "machine_nozzle_size")


class ConformalError(Exception):
    """A failure to tell the user about; the G-code stays as it was."""


def resplit(data: List[str], combined: str) -> List[str]:
    """Cuts the combined file back into Cura's list shape.

    conformal changes values inside a few header lines and inserts its block after the last layer
    (`;LAYER:n` … `;TIME_ELAPSED:`), so every original element keeps its line count; the block is
    split at its `;LAYER:` lines into one element per new layer.
    """
    lines = combined.splitlines(keepends=True)
    counts = [len(part.splitlines(keepends=True)) for part in data]
    block_lines = len(lines) - sum(counts)
    last_layer = max((i for i, part in enumerate(data) if part.startswith(";LAYER:")), default=None)
    if last_layer is None or block_lines <= 0:
        raise ConformalError("conformal's output does not have the shape of Cura's G-code with layers added.")
    out = []
    at = 0
    for i, count in enumerate(counts):
        out.append("".join(lines[at:at + count]))
        at += count
        if i == last_layer:
            out += split_layers(lines[at:at + block_lines])
            at += block_lines
    if "".join(out) != combined:
        raise ConformalError("conformal's output could not be cut back into Cura's layers.")
    return out


def split_layers(block: List[str]) -> List[str]:
    """The block as one element per `;LAYER:` line; what comes before the first joins it."""
    parts = []  # type: List[str]
    current = ""
    for line in block:
        if line.startswith(";LAYER:") and ";LAYER:" in current:
            parts.append(current)
            current = ""
        current += line
    parts.append(current)
    return parts


def scene_to_gcode(vertex: Tuple[float, float, float], width: float, depth: float, center_is_zero: bool) -> Tuple[float, float, float]:
    """Cura's world frame is y-up, centred on the plate; G-code is z-up from the plate's corner."""
    x, y, z = vertex
    if center_is_zero:
        return (x, -z, y)
    return (width / 2 + x, depth / 2 - z, y)


def printable_nodes():
    """The models CuraEngine slices: sliceable, with a mesh, on the plate, and not modifier meshes."""
    from UM.Scene.Iterator.DepthFirstIterator import DepthFirstIterator
    root = Application.getInstance().getController().getScene().getRoot()
    for node in DepthFirstIterator(root):
        if not node.callDecoration("isSliceable") or node.getMeshData() is None:
            continue
        if getattr(node, "isOutsideBuildArea", lambda: False)():
            continue
        stack = node.callDecoration("getStack")
        modifier = stack is not None and any(stack.getProperty(key, "value")
                                             for key in ("infill_mesh", "cutting_mesh", "support_mesh", "anti_overhang_mesh"))
        if not modifier:
            yield node


def write_scene_stl(path: str) -> int:
    """Writes the placed models as one binary STL in G-code coordinates; returns the triangle count."""
    stack = Application.getInstance().getGlobalContainerStack()
    width = float(stack.getProperty("machine_width", "value"))
    depth = float(stack.getProperty("machine_depth", "value"))
    center_is_zero = bool(stack.getProperty("machine_center_is_zero", "value"))
    triangles = []
    for node in printable_nodes():
        mesh = node.getMeshData().getTransformed(node.getWorldTransformation())
        vertices = mesh.getVertices()
        indices = mesh.getIndices()
        corners = indices.reshape(-1) if indices is not None else range(len(vertices))
        placed = [scene_to_gcode(tuple(float(c) for c in vertices[i]), width, depth, center_is_zero) for i in corners]
        triangles += [placed[k:k + 3] for k in range(0, len(placed) - 2, 3)]
    with open(path, "wb") as out:
        out.write(b"conformal: Cura's build plate, in G-code coordinates".ljust(80, b" "))
        out.write(struct.pack("<I", len(triangles)))
        for a, b, c in triangles:
            out.write(struct.pack("<12fH", 0.0, 0.0, 0.0, *a, *b, *c, 0))
    return len(triangles)
