"""Runs ConformalPattern in Cura's machinery on a CuraEngine file, for the Rust integration test:
  run_in_cura.py GCODE STL PATTERN LAYERS OUT
writes the joined result to OUT, and on stdout the first line of each element, one a line."""

import sys

import cura_harness

gcode, stl, pattern, layers, out = sys.argv[1:6]
cura_harness.application()
with open(gcode) as f:
    data = cura_harness.cura_list(f.read())
result = cura_harness.script({"binary": cura_harness.binary(), "mesh": stl, "pattern": pattern, "layers": layers}).execute(data)
with open(out, "w") as f:
    f.write("".join(result))
for element in result:
    print(element.splitlines()[0] if element else "")
