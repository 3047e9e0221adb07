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
    /// A Cura file that gives neither extruder's start or end code (Cura saves only settings
    /// changed from the machine's definition): the switch ran none; and `standby`, where the
    /// standby temperature was Cura's default too.
    SwitchWithoutExtruderCode { from: u8, to: u8, standby: Option<f64> },
}

impl Warning {
    /// How the command line heads it: `warning`, `left out` or `note`.
    pub fn kind(&self) -> &'static str {
        match self {
            Warning::GivenOffsetMisfits { .. } | Warning::Collisions(_) | Warning::SwitchWithoutExtruderCode { .. } => {
                "warning"
            }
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
            Warning::SwitchWithoutExtruderCode { from, to, standby } => {
                write!(
                    f,
                    "the G-code gives no extruder start or end code for T{from} or T{to} (Cura saves only the settings changed from the machine's definition, and its command line none): the switch runs none, so T{to} must be loaded"
                )?;
                match standby {
                    Some(standby) => write!(f, ", and it leaves T{from} at Cura's default standby, {standby} °C"),
                    None => Ok(()),
                }
            }
            Warning::PrintAboveMesh { max, median } => write!(
                f,
                "the mandrel's printed top stands up to {max:.3} mm above the mesh under the pattern (median {median:.3} mm), more than a layer height: the first layer keeps --min-gap above the print, not the mesh"
            ),
        }
    }
}
