//! What each conformal layer prints: the layer strategies.

use std::str::FromStr;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LayerStrategy {
    /// The paper's: every other layer runs the same path backwards, starting where the last ended.
    Reverse,
    /// Every layer runs the same path the same way.
    Same,
    /// Layer k is turned k × degrees about each pattern's centre, for cross-plied lattices.
    Rotate(f64),
    /// The patterns take turns: layer k prints the k-th (cycling), alone.
    Alternate,
}

impl FromStr for LayerStrategy {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "reverse" => Ok(Self::Reverse),
            "same" => Ok(Self::Same),
            "alternate" => Ok(Self::Alternate),
            _ => match text.strip_prefix("rotate=").map(str::parse::<f64>) {
                Some(Ok(deg)) if deg.is_finite() => Ok(Self::Rotate(deg)),
                _ => Err(format!("expected reverse, same, alternate or rotate=DEGREES, not `{text}`")),
            },
        }
    }
}

impl std::fmt::Display for LayerStrategy {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            Self::Reverse => f.write_str("reverse"),
            Self::Same => f.write_str("same"),
            Self::Rotate(deg) => write!(f, "rotate={deg}"),
            Self::Alternate => f.write_str("alternate"),
        }
    }
}

/// What a layer's paths are made from: some patterns, turned.
#[derive(Debug, Clone, PartialEq)]
pub struct Source {
    /// Indices into the patterns as given.
    pub patterns: Vec<usize>,
    pub turn_deg: f64,
}

/// How a layer is laid down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Course {
    /// The paths of `sources[i]`, in a fresh order.
    Fresh(usize),
    /// The previous layer's paths, in its order.
    Repeat,
    /// The previous layer's paths, last first, each backwards.
    Retrace,
}

/// The distinct sources, and each layer's course over them.
#[derive(Debug, Clone, PartialEq)]
pub struct LayerPlan {
    pub sources: Vec<Source>,
    pub courses: Vec<Course>,
}

impl LayerStrategy {
    pub fn plan(&self, layers: usize, patterns: usize) -> LayerPlan {
        let all = Source { patterns: (0..patterns).collect(), turn_deg: 0.0 };
        match *self {
            Self::Reverse | Self::Same => {
                let again = if *self == Self::Reverse { Course::Retrace } else { Course::Repeat };
                let courses = (0..layers).map(|k| if k == 0 { Course::Fresh(0) } else { again }).collect();
                LayerPlan { sources: vec![all], courses }
            }
            Self::Rotate(step) => {
                let mut sources: Vec<Source> = Vec::new();
                let courses = (0..layers)
                    .map(|k| {
                        let turn_deg = (k as f64 * step).rem_euclid(360.0);
                        let found = sources.iter().position(|s| s.turn_deg == turn_deg);
                        Course::Fresh(found.unwrap_or_else(|| {
                            sources.push(Source { patterns: all.patterns.clone(), turn_deg });
                            sources.len() - 1
                        }))
                    })
                    .collect();
                LayerPlan { sources, courses }
            }
            Self::Alternate => LayerPlan {
                sources: (0..patterns).map(|i| Source { patterns: vec![i], turn_deg: 0.0 }).collect(),
                courses: (0..layers).map(|k| Course::Fresh(k % patterns)).collect(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_projects_each_distinct_turn_once() {
        let plan = LayerStrategy::Rotate(90.0).plan(6, 2);
        let turns: Vec<f64> = plan.sources.iter().map(|s| s.turn_deg).collect();
        assert_eq!(turns, [0.0, 90.0, 180.0, 270.0]);
        assert_eq!(plan.courses[4], Course::Fresh(0));
        assert_eq!(plan.courses[5], Course::Fresh(1));
    }

    #[test]
    fn alternate_cycles_the_patterns() {
        let plan = LayerStrategy::Alternate.plan(5, 2);
        assert_eq!(plan.sources[1].patterns, [1]);
        let fresh: Vec<Course> = [0, 1, 0, 1, 0].into_iter().map(Course::Fresh).collect();
        assert_eq!(plan.courses, fresh);
    }

    #[test]
    fn strategies_parse() {
        assert_eq!("rotate=-45".parse(), Ok(LayerStrategy::Rotate(-45.0)));
        assert!("rotate=x".parse::<LayerStrategy>().unwrap_err().contains("rotate=DEGREES"));
        assert!("spin".parse::<LayerStrategy>().is_err());
        for text in ["reverse", "same", "alternate", "rotate=22.5"] {
            assert_eq!(text.parse::<LayerStrategy>().unwrap().to_string(), text);
        }
    }
}
