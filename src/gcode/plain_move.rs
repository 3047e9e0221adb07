//! The plain move, `G0`/`G1` with its words and nothing else: most of a slicer's lines, which the
//! readers take from their words' text rather than through the full reading of a line.

use super::scan;

/// A plain `G0`/`G1` move with X, Y or Z (the fast path's lines): whether it is a rapid, its
/// words' text, and where it ends in `text` (at a line ending or the end of `text`). `None` for
/// anything to run in full. Reading up to the line ending lets a reader take a move straight
/// from the file, before it has looked for the line's end or a comment.
pub fn plain_move(text: &[u8]) -> Option<PlainMove<'_>> {
    let ends_word = |c: &u8| matches!(c, b' ' | b'\t' | b'\r' | b'\n');
    let rapid = match text {
        [b'G', b'0', rest @ ..] if rest.first().is_none_or(ends_word) => true,
        [b'G', b'1', rest @ ..] if rest.first().is_none_or(ends_word) => false,
        _ => return None,
    };
    let mut words: [Option<&[u8]>; 5] = [None; 5]; // X Y Z E F
    let mut at = 2;
    let end = loop {
        while at < text.len() && (text[at] == b' ' || text[at] == b'\t') {
            at += 1;
        }
        let letter = match text.get(at) {
            None | Some(b'\n') => break at,
            Some(b'\r') if text.get(at + 1) == Some(&b'\n') => break at,
            Some(&letter) => letter,
        };
        let start = at + 1;
        at = start + scan::number_len(&text[start..]);
        if at == start || text.get(at).is_some_and(|c| !ends_word(c)) {
            return None; // an exponent, a letter without a number, or text: the full reader decides
        }
        let slot = match letter {
            b'X' => 0,
            b'Y' => 1,
            b'Z' => 2,
            b'E' => 3,
            b'F' => 4,
            _ => return None,
        };
        words[slot] = Some(&text[start..at]); // a word given twice: its last, as the full reading keeps
    };
    if words[0].is_none() && words[1].is_none() && words[2].is_none() {
        return None; // an E-only move may be a retraction
    }
    Some(PlainMove { rapid, words, end })
}

/// A plain move's reading: whether it is a rapid, the text of its X, Y, Z, E and F numbers (the
/// last of each), and where it ends in the text it was read from.
#[derive(Clone, Copy)]
pub struct PlainMove<'a> {
    pub rapid: bool,
    pub words: [Option<&'a [u8]>; 5],
    pub end: usize,
}

impl PlainMove<'_> {
    /// Its X, Y, Z, E and F as numbers, for [`MachineState::go`]; `None` when one does not read
    /// as a finite number, which the full reading then decides.
    ///
    /// [`MachineState::go`]: super::machine::MachineState::go
    #[inline]
    pub fn numbers(&self) -> Option<[Option<f64>; 5]> {
        let mut axes = [None; 5];
        for (axis, word) in axes.iter_mut().zip(self.words) {
            if let Some(word) = word {
                *axis = Some(scan::number(word).filter(|v| v.is_finite())?);
            }
        }
        Some(axes)
    }

    /// Where the next line starts in the text it was read from.
    #[inline]
    pub fn next_line(&self, text: &[u8]) -> usize {
        self.end + text[self.end..].iter().take(2).position(|c| *c == b'\n').map_or(0, |i| i + 1)
    }
}
