//! What a job has to say that does not stop it: values the caller prints (or shows) as it likes.

/// Something a job noticed and went on past.
#[derive(Debug, Clone, PartialEq)]
pub enum Warning {
    /// A given offset leaves this many of the sampled outer-wall points off the mesh.
    GivenOffsetMisfits { misfit: usize, samples: usize },
    /// Points meet the head or too steep a slope, and were printed all the same
    /// ([`crate::OnCollision::Warn`]); the summary says how many and the worst.
    Collisions(String),
    /// Points that meet the head or too steep a slope were left out ([`crate::OnCollision::Skip`]).
    LeftOut(String),
    /// Points left out where the layers' normal offset would cross itself.
    Clipped(usize),
    /// The mandrel's printed top stood more than a layer height above the mesh under the pattern.
    PrintAboveMesh { max: f64, median: f64 },
    /// A Cura file without its extruders' settings: the switch to `to` ran no extruder start or
    /// end code and left `from` at Cura's default standby.
    SwitchWithoutExtruderSettings { from: u8, to: u8, standby: f64 },
}

impl Warning {
    /// How the command line heads it: `warning`, `left out` or `note`.
    pub fn kind(&self) -> &'static str {
        match self {
            Warning::GivenOffsetMisfits { .. }
            | Warning::Collisions(_)
            | Warning::SwitchWithoutExtruderSettings { .. } => "warning",
            Warning::LeftOut(_) => "left out",
            Warning::Clipped(_) | Warning::PrintAboveMesh { .. } => "note",
        }
    }

    /// Whether it only says what was measured, for a user who asks to hear more.
    pub fn is_detail(&self) -> bool {
        matches!(self, Warning::PrintAboveMesh { .. })
    }
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            Warning::GivenOffsetMisfits { misfit, samples } => {
                write!(f, "with the given --offset, {misfit} of {samples} outer-wall points are off the mesh")
            }
            Warning::Collisions(summary) | Warning::LeftOut(summary) => f.write_str(summary),
            Warning::Clipped(n) => write!(
                f,
                "{n} points left out where the layers' normal offset would cross itself (a concave region tighter than the offset)"
            ),
            Warning::SwitchWithoutExtruderSettings { from, to, standby } => write!(
                f,
                "the G-code gives none of its extruders' own settings (Cura saves ;SETTING_3 only for settings changed from the profile, and its command line none): the switch to T{to} runs no extruder start or end code, so T{to} must be loaded, and leaves T{from} at Cura's default standby, {standby} °C"
            ),
            Warning::PrintAboveMesh { max, median } => write!(
                f,
                "the mandrel's printed top stands up to {max:.3} mm above the mesh under the pattern (median {median:.3} mm), more than a layer height: the first layer keeps --min-gap above the print, not the mesh"
            ),
        }
    }
}
