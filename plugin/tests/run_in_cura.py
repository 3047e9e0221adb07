"""Runs ConformalPattern in Cura's machinery on a CuraEngine file, for the Rust integration test:
  run_in_cura.py GCODE STL PATTERN LAYERS OUT
writes the joined result to OUT, and on stdout the first line of each element, one a line."""

import sys

import cura_harness

gcode, stl, pattern, layers, out = sys.argv[1:6]
cura_harness.application()
data = cura_harness.cura_list(open(gcode).read())
result = cura_harness.script({"binary": cura_harness.binary(), "mesh": stl, "pattern": pattern, "layers": layers}).execute(data)
open(out, "w").write("".join(result))
for element in result:
    print(element.splitlines()[0] if element else "")
