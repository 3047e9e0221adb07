//! The pattern spec grammar: `NAME` or `NAME:key=value,key=value`, where a value may itself be a
//! comma-separated list (`center=100,120`): a comma-separated item without `=` continues the value
//! before it.

use nom::bytes::complete::take_while1;
use nom::character::complete::char;
use nom::combinator::{all_consuming, opt};
use nom::multi::separated_list1;
use nom::sequence::{preceded, separated_pair};
use nom::{IResult, Parser};

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PatternError {
    #[error("pattern spec `{0}` is malformed: expected NAME or NAME:key=value,key=value")]
    Malformed(String),
    #[error("unknown pattern `{name}`; the patterns are: {accepted}")]
    UnknownPattern { name: String, accepted: String },
    #[error("{pattern}: unknown parameter `{key}`; it takes: {accepted}")]
    UnknownKey { pattern: String, key: String, accepted: String },
    #[error("{pattern}: parameter `{key}` is given twice")]
    Repeated { pattern: String, key: String },
    #[error("{pattern}: `{key}={value}` is not valid: {expected}")]
    BadValue { pattern: String, key: String, value: String, expected: String },
    #[error("{pattern}: {problem}")]
    Invalid { pattern: String, problem: String },
    /// A problem inside a pattern's file, at a line when it has one.
    #[error("{path}{}: {problem}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    File { path: String, line: Option<usize>, problem: String },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    pub name: String,
    pub params: Vec<(String, String)>,
    /// Keys whose values are the catalog's defaults rather than the user's.
    pub defaulted: Vec<String>,
}

fn word(i: &str) -> IResult<&str, &str> {
    take_while1(|c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-')(i)
}

fn item(i: &str) -> IResult<&str, &str> {
    take_while1(|c: char| c != ',' && c != '=')(i)
}

/// `key=value` or a bare continuation item.
fn entry(i: &str) -> IResult<&str, (Option<&str>, &str)> {
    let keyed = separated_pair(word, char('='), item).map(|(k, v)| (Some(k), v));
    nom::branch::alt((keyed, item.map(|v| (None, v)))).parse(i)
}

impl Spec {
    pub fn parse(text: &str) -> Result<Self, PatternError> {
        let malformed = || PatternError::Malformed(text.to_string());
        let grammar = (word, opt(preceded(char(':'), separated_list1(char(','), entry))));
        let (_, (name, entries)) = all_consuming(grammar).parse(text.trim()).map_err(|_| malformed())?;
        let mut params: Vec<(String, String)> = Vec::new();
        for (key, value) in entries.unwrap_or_default() {
            match (key, params.last_mut()) {
                (Some(key), _) => {
                    if params.iter().any(|(k, _)| k == key) {
                        return Err(PatternError::Repeated { pattern: name.to_string(), key: key.to_string() });
                    }
                    params.push((key.to_string(), value.trim().to_string()));
                }
                (None, Some((_, last))) => {
                    last.push(',');
                    last.push_str(value.trim());
                }
                (None, None) => return Err(malformed()),
            }
        }
        Ok(Self { name: name.to_string(), params, defaulted: Vec::new() })
    }

    pub fn is_default(&self, key: &str) -> bool {
        self.defaulted.iter().any(|k| k == key)
    }

    pub fn get(&self, key: &str) -> Option<&str> {
        self.params.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    /// Refuses any key outside `accepted`.
    pub fn check_keys(&self, accepted: &[&str]) -> Result<(), PatternError> {
        match self.params.iter().find(|(k, _)| !accepted.contains(&k.as_str())) {
            None => Ok(()),
            Some((key, _)) => Err(PatternError::UnknownKey {
                pattern: self.name.clone(),
                key: key.clone(),
                accepted: accepted.join(", "),
            }),
        }
    }

    pub fn bad_value(&self, key: &str, expected: &str) -> PatternError {
        PatternError::BadValue {
            pattern: self.name.clone(),
            key: key.to_string(),
            value: self.get(key).unwrap_or_default().to_string(),
            expected: expected.to_string(),
        }
    }

    /// A finite number, or `None` when the key is absent.
    pub fn number(&self, key: &str, expected: &str) -> Result<Option<f64>, PatternError> {
        let Some(text) = self.get(key) else { return Ok(None) };
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(Some(v)),
            _ => Err(self.bad_value(key, expected)),
        }
    }

    /// A number above zero, or `None` when the key is absent.
    pub fn positive(&self, key: &str, unit: &str) -> Result<Option<f64>, PatternError> {
        let expected = format!("a number above 0 ({unit})");
        match self.number(key, &expected)? {
            Some(v) if v <= 0.0 => Err(self.bad_value(key, &expected)),
            v => Ok(v),
        }
    }

    /// A whole number in `range`, or `None` when the key is absent.
    pub fn whole(&self, key: &str, range: std::ops::RangeInclusive<u32>) -> Result<Option<u32>, PatternError> {
        let Some(text) = self.get(key) else { return Ok(None) };
        let expected = format!("a whole number from {} to {}", range.start(), range.end());
        text.parse::<u32>().ok().filter(|v| range.contains(v)).map(Some).ok_or_else(|| self.bad_value(key, &expected))
    }

    /// `true` or `false`, or `None` when the key is absent.
    pub fn flag(&self, key: &str) -> Result<Option<bool>, PatternError> {
        match self.get(key) {
            None => Ok(None),
            Some("true") => Ok(Some(true)),
            Some("false") => Ok(Some(false)),
            Some(_) => Err(self.bad_value(key, "true or false")),
        }
    }

    pub fn invalid(&self, problem: impl Into<String>) -> PatternError {
        PatternError::Invalid { pattern: self.name.clone(), problem: problem.into() }
    }

    /// A list of exactly `n` finite numbers, or `None` when the key is absent.
    pub fn numbers(&self, key: &str, n: usize, expected: &str) -> Result<Option<Vec<f64>>, PatternError> {
        let Some(text) = self.get(key) else { return Ok(None) };
        let values: Option<Vec<f64>> =
            text.split(',').map(|t| t.trim().parse::<f64>().ok().filter(|v| v.is_finite())).collect();
        match values {
            Some(v) if v.len() == n => Ok(Some(v)),
            _ => Err(self.bad_value(key, expected)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_may_hold_commas() {
        let spec = Spec::parse("hilbert:order=4,center=100.5,-20,rotate=30").unwrap();
        assert_eq!(spec.name, "hilbert");
        assert_eq!(spec.get("center"), Some("100.5,-20"));
        assert_eq!(spec.get("rotate"), Some("30"));
        assert_eq!(Spec::parse("hilbert").unwrap().params, vec![]);
    }

    #[test]
    fn malformed_specs_are_refused() {
        for bad in ["", ":order=3", "hilbert:", "hilbert:=3", "hilbert:3", "hilbert:order=3,,size=2"] {
            assert!(matches!(Spec::parse(bad), Err(PatternError::Malformed(_))), "{bad}");
        }
        assert!(matches!(Spec::parse("hilbert:order=3,order=4"), Err(PatternError::Repeated { .. })));
    }
}
