//! Every pattern this build knows, with its parameters: the one table that `conformal patterns`
//! prints, that specs are checked against, and that supplies the defaults.

use super::{PatternError, Spec};

pub struct Param {
    pub key: &'static str,
    pub unit: &'static str,
    /// Read as if the user had written it; `None` when the default is derived (said in `about`).
    pub default: Option<&'static str>,
    pub about: &'static str,
}

pub struct Kind {
    pub name: &'static str,
    pub about: &'static str,
    pub params: &'static [Param],
    /// Patterns read from a file take `file` and `keep`.
    pub from_file: bool,
}

const fn param(key: &'static str, unit: &'static str, default: Option<&'static str>, about: &'static str) -> Param {
    Param { key, unit, default, about }
}

/// Where any pattern goes; see `placement.rs`.
pub const PLACEMENT: &[Param] = &[
    param("center", "mm,mm", None, "where the pattern's centre goes [default: the footprint's centre]"),
    param("rotate", "degrees", Some("0"), "turn about the pattern's centre, counter-clockwise seen against the rays"),
    param("size", "mm", None, "scale so that the longer side of the pattern's box is this long"),
    param("fit", "footprint", None, "scale to fit the footprint, less the margin"),
    param(
        "margin",
        "mm",
        None,
        "kept clear inside the footprint's edge, by fit and by patterns that fill the footprint [default: 10% of its shorter side]",
    ),
];

pub const FILE: &[Param] = &[
    param("file", "path", None, "the file to read (required)"),
    param(
        "keep",
        "true|false",
        Some("false"),
        "keep the file's own coordinates: bed coordinates in the filter, the mesh's in `project`",
    ),
];

pub const KINDS: &[Kind] = &[
    Kind {
        name: "hilbert",
        about: "Hilbert's space-filling curve, from the paper's L-system; one continuous path. Sized to fit the footprint unless size is given.",
        params: &[param("order", "", Some("4"), "the curve's order, 1 to 12: 4^order points")],
        from_file: false,
    },
    Kind {
        name: "hexagonal",
        about: "A honeycomb: rows × cols hexagonal cells sharing their walls, with walls in three directions 60° apart. Drawn as the fewest continuous paths the lattice allows, no wall twice.",
        params: &[
            param("cell", "mm", Some("5"), "the length of a cell's edge"),
            param("rows", "", None, "rows of cells [default: as many as fill the footprint]"),
            param("cols", "", None, "cells in a row [default: as many as fill the footprint]"),
            param("retrace", "true|false", Some("false"), "one continuous path, printing the fewest walls twice"),
        ],
        from_file: false,
    },
    Kind {
        name: "reentrant",
        about: "The paper's auxetic re-entrant honeycomb: struts along the cell's vertical axis, legs leaning inwards, mirrored about it. As continuous as hexagonal.",
        params: &[
            param("cell", "mm", Some("5"), "the leg length; the strut is twice it unless given"),
            param("strut", "mm", None, "the strut (the paper's F) [default: 2 × cell]"),
            param("leg", "mm", None, "the leg (the paper's G) [default: cell]"),
            param(
                "angle",
                "degrees",
                Some("30"),
                "the re-entrant angle: how far the legs lean in from the horizontal, above 0 and below 90",
            ),
            param("rows", "", None, "rows of cells [default: as many as fill the footprint]"),
            param("cols", "", None, "cells in a row [default: as many as fill the footprint]"),
            param("retrace", "true|false", Some("false"), "one continuous path, printing the fewest walls twice"),
        ],
        from_file: false,
    },
    Kind {
        name: "sine",
        about: "Parallel sinusoids along X, one path each.",
        params: &[
            param("amplitude", "mm", Some("1"), "half the peak-to-peak height"),
            param("wavelength", "mm", Some("10"), "the length of one period"),
            param("spacing", "mm", Some("5"), "between neighbouring curves' axes"),
            param("count", "", None, "how many curves [default: as many as fill the footprint]"),
            param("length", "mm", None, "each curve's length [default: the footprint's width]"),
        ],
        from_file: false,
    },
    Kind {
        name: "zigzag",
        about: "A raster: lines along X joined end to end into one continuous path.",
        params: &[
            param("spacing", "mm", Some("2"), "between neighbouring lines"),
            param("width", "mm", None, "the length of each line [default: the footprint's width]"),
            param("height", "mm", None, "the span across the lines [default: the footprint's height]"),
        ],
        from_file: false,
    },
    Kind {
        name: "spiral",
        about: "An Archimedean spiral from its centre outwards; one continuous path.",
        params: &[
            param("spacing", "mm", Some("2"), "between neighbouring turns"),
            param("radius", "mm", None, "the outer radius [default: half the footprint's shorter side]"),
        ],
        from_file: false,
    },
    Kind {
        name: "lsystem",
        about: "Any L-system, walked by a turtle: F draws a step, f moves without drawing, + and - turn left and right, | turns back, [ and ] save and restore the turtle; other symbols only rewrite. Rules are SYMBOL->BODY, separated by ; (in a file: one per line, with key = value lines for the rest). Sized to fit the footprint unless step or size is given.",
        params: &[
            param("axiom", "", None, "the starting string (required, here or in the file)"),
            param("rules", "", None, "SYMBOL->BODY;SYMBOL->BODY"),
            param("angle", "degrees", Some("90"), "the turn of + and -"),
            param("iterations", "", Some("4"), "how many times the rules are applied, 0 to 30"),
            param("step", "mm", None, "the length of one F [default: sized to fit the footprint]"),
            param("draw", "symbols", Some("F"), "the symbols that draw a step"),
            param("move", "symbols", Some("f"), "the symbols that move a step without drawing"),
            param("file", "path", None, "a file with the axiom, rules and parameters; the spec's own keys win"),
        ],
        from_file: false,
    },
    Kind {
        name: "points",
        about: "Your own paths from a text file: x,y[,z] per line, comma or whitespace separated; a blank line starts a new path; # starts a comment; a first line of column names is skipped.",
        params: &[],
        from_file: true,
    },
    Kind {
        name: "svg",
        about: "The paths, lines, polylines, polygons, rects, circles and ellipses of an SVG (Inkscape, KiCad, ...), with their transforms, in mm through the document's width, height and viewBox, y up from the page's bottom-left corner, curves flattened.",
        params: &[param("tolerance", "mm", Some("0.01"), "the largest gap between a curve and its flattened chords")],
        from_file: true,
    },
    Kind {
        name: "gcode",
        about: "The extrusion moves of a planar G-code, one path per uninterrupted extrusion: travels, retractions and layer changes separate paths. Skirt and brim (by ;TYPE:) and anything before the first layer marker are left out.",
        params: &[param("layer", "N|all", Some("1"), "which printed height to take, counting from the lowest, or all")],
        from_file: true,
    },
];

pub fn kind(name: &str) -> Result<&'static Kind, PatternError> {
    KINDS.iter().find(|k| k.name == name).ok_or_else(|| PatternError::UnknownPattern {
        name: name.to_string(),
        accepted: KINDS.iter().map(|k| k.name).collect::<Vec<_>>().join(", "),
    })
}

impl Kind {
    fn all_params(&self) -> impl Iterator<Item = &'static Param> {
        let file: &'static [Param] = if self.from_file { FILE } else { &[] };
        self.params.iter().chain(file).chain(PLACEMENT)
    }

    /// Refuses keys this kind does not take, then fills in the defaults.
    pub fn complete(&self, spec: &mut Spec) -> Result<(), PatternError> {
        let keys: Vec<&str> = self.all_params().map(|p| p.key).collect();
        spec.check_keys(&keys)?;
        for p in self.all_params() {
            if let (Some(default), None) = (p.default, spec.get(p.key)) {
                spec.params.push((p.key.to_string(), default.to_string()));
                spec.defaulted.push(p.key.to_string());
            }
        }
        Ok(())
    }
}

/// Appends `text` in lines of at most 100 columns.
fn wrap(out: &mut String, text: &str, first: &str, rest: &str) {
    let mut line = String::from(first);
    for word in text.split(' ') {
        if line.len() > rest.len() && line.chars().count() + 1 + word.chars().count() > 100 {
            out.push_str(line.trim_end());
            out.push('\n');
            line = String::from(rest);
        } else if line.len() > first.len().min(rest.len()) && !line.ends_with(' ') {
            line.push(' ');
        }
        line.push_str(word);
    }
    out.push_str(line.trim_end());
    out.push('\n');
}

/// The text of `conformal patterns`.
pub fn listing() -> String {
    let mut out = String::from(
        "Patterns are given as NAME or NAME:key=value,key=value (a value may hold commas: center=100,120).\n\n",
    );
    let describe = |out: &mut String, params: &[Param]| {
        for p in params {
            let unit = if p.unit.is_empty() { String::new() } else { format!(" ({})", p.unit) };
            let default = p.default.map(|d| format!(" [default: {d}]")).unwrap_or_default();
            wrap(out, &format!("{}{unit}: {}{default}", p.key, p.about), "    ", "        ");
        }
    };
    for kind in KINDS {
        out.push_str(kind.name);
        out.push('\n');
        wrap(&mut out, kind.about, "  ", "  ");
        describe(&mut out, kind.params);
        if kind.from_file {
            describe(&mut out, FILE);
        }
        out.push('\n');
    }
    out.push_str("Every pattern also takes the placement keys:\n");
    describe(&mut out, PLACEMENT);
    wrap(
        &mut out,
        "Without size or fit, patterns measured in mm keep their size; hilbert and an lsystem without step fit the footprint.",
        "",
        "",
    );
    out
}
