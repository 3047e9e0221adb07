//! Byte-level G-code scanning: lines by memchr, words by hand, numbers in f64.
//!
//! The `gcode` crate is not used: it cannot reproduce a file, reads numbers as f32 (absolute E
//! loses millimetres over a print), misreads `X1e-3`, and is many times slower (see
//! docs/design.md).

use memchr::{memchr, memchr2};

/// One line of the file: `text` without its ending, `end` the offset just past its ending.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line<'a> {
    pub start: usize,
    pub text: &'a [u8],
    pub end: usize,
}

impl<'a> Line<'a> {
    /// The line ending as written (`\n`, `\r\n`, or nothing on a last line without one).
    pub fn ending<'b>(&self, file: &'b [u8]) -> &'b [u8] {
        &file[self.start + self.text.len()..self.end]
    }

    /// The command: the part before any `;` comment, without the line number (`N123 `) and
    /// checksum (`*71`) that a host adds for the serial line and some files keep, and starting at
    /// its first word (so numbered and indented lines meet the readers' fast paths too).
    pub fn code(&self) -> &'a [u8] {
        let code = match memchr2(b';', b'*', self.text) {
            Some(i) => &self.text[..i],
            None => self.text,
        };
        let code = match code.first() {
            Some(b'N' | b'n') => {
                let digits = code[1..].iter().take_while(|c| c.is_ascii_digit()).count();
                if digits > 0 { &code[1 + digits..] } else { code }
            }
            _ => code,
        };
        code.trim_ascii_start()
    }

    /// The comment's text after `;`, if the line is a comment alone (Cura's metadata lines).
    pub fn comment(&self) -> Option<&'a [u8]> {
        self.text.strip_prefix(b";")
    }
}

/// Where the file's first line starts: a UTF-8 byte-order mark belongs to no line (it still
/// passes through: files are copied by byte ranges, not by lines).
pub fn text_start(file: &[u8]) -> usize {
    if file.starts_with(b"\xEF\xBB\xBF") { 3 } else { 0 }
}

/// The line that starts at `at`, which must be before the end of `file`.
pub fn line_at(file: &[u8], at: usize) -> Line<'_> {
    let (text_end, end) = match memchr(b'\n', &file[at..]) {
        Some(i) => {
            let nl = at + i;
            let text_end = if nl > at && file[nl - 1] == b'\r' { nl - 1 } else { nl };
            (text_end, nl + 1)
        }
        None => (file.len(), file.len()),
    };
    Line { start: at, text: &file[at..text_end], end }
}

/// The file's lines.
pub fn lines(file: &[u8]) -> impl Iterator<Item = Line<'_>> {
    let mut at = text_start(file);
    std::iter::from_fn(move || {
        let line = (at < file.len()).then(|| line_at(file, at))?;
        at = line.end;
        Some(line)
    })
}

/// The words of a code part: an ASCII letter (upper-cased) and the number after it. A letter
/// without a number (`G28 X`) reads as NaN; text that is not a number stops the scan, so a word
/// like `M117 Printing` yields only M117.
pub fn words(code: &[u8]) -> impl Iterator<Item = (u8, f64)> + '_ {
    let mut at = 0;
    std::iter::from_fn(move || {
        while at < code.len() && (code[at] == b' ' || code[at] == b'\t') {
            at += 1;
        }
        let letter = code.get(at)?.to_ascii_uppercase();
        if !letter.is_ascii_alphabetic() {
            return None;
        }
        at += 1;
        let start = at;
        while at < code.len() && matches!(code[at], b'0'..=b'9' | b'.' | b'-' | b'+' | b'e' | b'E') {
            // An exponent only belongs to the number when a digit, sign or dot came before it.
            if matches!(code[at], b'e' | b'E')
                && !code.get(at + 1).is_some_and(|c| c.is_ascii_digit() || *c == b'-' || *c == b'+')
            {
                break;
            }
            at += 1;
        }
        let text = &code[start..at];
        if text.is_empty() {
            return Some((letter, f64::NAN));
        }
        number(text).map(|v| (letter, v))
    })
}

/// How many of `text`'s first bytes can be part of a number in a plain move (digits, `.`, `-`,
/// `+`), looked at eight at a time: this is the inner loop of the reader's fast path.
pub fn number_len(text: &[u8]) -> usize {
    const ONES: u64 = 0x0101_0101_0101_0101;
    const HIGH: u64 = 0x8080_8080_8080_8080;
    let mut n = 0;
    while let Some(chunk) = text.get(n..n + 8) {
        let x = u64::from_le_bytes(chunk.try_into().expect("eight bytes"));
        // Per byte, on its low seven bits (no carry crosses a byte): the high bit of each sum
        // answers one question, and bytes of 0x80 and over are never number characters.
        let y = x & !HIGH;
        let at_least_2b = (y + 0x55 * ONES) & HIGH;
        let at_most_39 = !(y + 0x46 * ONES) & HIGH;
        let not = |byte: u64| ((y ^ (byte * ONES)) + 0x7F * ONES) & HIGH;
        let good = at_least_2b & at_most_39 & not(b',' as u64) & not(b'/' as u64) & !(x & HIGH);
        let bad = !good & HIGH;
        if bad != 0 {
            return n + (bad.trailing_zeros() / 8) as usize;
        }
        n += 8;
    }
    n + text[n..].iter().take_while(|c| is_number_byte(**c)).count()
}

fn is_number_byte(c: u8) -> bool {
    matches!(c, b'0'..=b'9' | b'.' | b'-' | b'+')
}

/// Powers of ten that f64 holds exactly.
const POW10: [f64; 16] = [1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15];

/// A G-code number, as `str::parse::<f64>` reads it.
///
/// Slicers write plain decimals (`-12.345`): up to 15 digits are an exact integer over an exact
/// power of ten, and one IEEE division rounds that quotient correctly, which is the correctly
/// rounded value of the decimal: the same f64 the standard parser gives, ten times faster.
/// Anything else (exponents, long digit strings) goes to the standard parser.
pub fn number(text: &[u8]) -> Option<f64> {
    let (negative, digits) = match text.first() {
        Some(b'-') => (true, &text[1..]),
        Some(b'+') => (false, &text[1..]),
        _ => (false, text),
    };
    // The whole part's digits, then the fraction's, each in a loop of its own: one test a digit,
    // where one loop over both tested for the point and the count at every digit too.
    let mut mantissa: u64 = 0;
    let mut at = 0;
    let mut digits_from = |at: &mut usize| {
        while let Some(d) = digits.get(*at).map(|c| c.wrapping_sub(b'0')).filter(|d| *d < 10) {
            mantissa = mantissa.wrapping_mul(10).wrapping_add(u64::from(d));
            *at += 1;
        }
    };
    digits_from(&mut at);
    let whole = at;
    if digits.get(at) == Some(&b'.') {
        at += 1;
    }
    let point = at;
    digits_from(&mut at);
    let fraction = at - point;
    // Past 15 digits the mantissa may not be exact (and may have wrapped): the standard parser.
    if at != digits.len() || whole + fraction == 0 || whole + fraction > 15 {
        return std::str::from_utf8(text).ok()?.parse::<f64>().ok();
    }
    let value = mantissa as f64 / POW10[fraction];
    Some(if negative { -value } else { value })
}

/// Whether the number written `text` (a plain move's word: digits, points and signs) surely lies
/// within `lo..=hi`, told from its whole part: the number lies between that and the next whole
/// number away from zero, both of which f64 holds exactly. False says only that this cannot tell.
pub fn surely_within(text: &[u8], lo: f64, hi: f64) -> bool {
    let (negative, digits) = match text.first() {
        Some(b'-') => (true, &text[1..]),
        Some(b'+') => (false, &text[1..]),
        _ => (false, text),
    };
    let mut whole = 0i64;
    let mut n = 0;
    while let Some(d) = digits.get(n).map(|c| c.wrapping_sub(b'0')).filter(|d| *d < 10) {
        whole = whole * 10 + i64::from(d);
        n += 1;
        if n == 15 {
            return false;
        }
    }
    let decimals_only = |rest: &[u8]| rest.iter().all(u8::is_ascii_digit);
    if n == 0 || !digits.get(n).is_none_or(|c| *c == b'.' && decimals_only(&digits[n + 1..])) {
        return false;
    }
    let whole = whole as f64;
    let (floor, ceiling) = if negative { (-whole - 1.0, -whole) } else { (whole, whole + 1.0) };
    lo <= floor && ceiling <= hi
}

/// Whether two words are the same bytes: for the short words of a plain move, two loads of
/// each, where comparing slices calls `memcmp`.
pub fn same_word(a: &[u8], b: &[u8]) -> bool {
    let n = a.len();
    if n != b.len() {
        return false;
    }
    let eight = |w: &[u8], i: usize| u64::from_le_bytes(w[i..i + 8].try_into().expect("eight bytes"));
    let four = |w: &[u8], i: usize| u32::from_le_bytes(w[i..i + 4].try_into().expect("four bytes"));
    match n {
        8..=16 => eight(a, 0) == eight(b, 0) && eight(a, n - 8) == eight(b, n - 8),
        4..=7 => four(a, 0) == four(b, 0) && four(a, n - 4) == four(b, n - 4),
        _ => a == b,
    }
}

/// A `;KEY:value` metadata comment's value, when the comment starts with `key`.
pub fn meta<'a>(line: &Line<'a>, key: &[u8]) -> Option<&'a [u8]> {
    line.comment()?.strip_prefix(key)
}

pub fn parse_f64(bytes: &[u8]) -> Option<f64> {
    number(bytes.trim_ascii()).filter(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Eight bytes at a time count what one at a time counts, whatever the bytes.
        #[test]
        fn number_runs_are_measured_exactly(text in proptest::collection::vec(any::<u8>(), 0..40), number in "[-+.0-9]{0,20}") {
            let mut bytes = number.into_bytes();
            bytes.extend(text);
            let expected = bytes.iter().take_while(|c| is_number_byte(**c)).count();
            prop_assert_eq!(number_len(&bytes), expected);
        }

        /// The fast reading of a decimal is the standard parser's, bit for bit.
        #[test]
        fn numbers_read_as_the_standard_parser_reads_them(int in 0u64..10_000_000, frac in 0u64..100_000_000, digits in 0usize..9, negative: bool) {
            let text = match digits {
                0 => format!("{}{int}", if negative { "-" } else { "" }),
                d => format!("{}{int}.{:0width$}", if negative { "-" } else { "" }, frac % 10u64.pow(d as u32), width = d),
            };
            let expected: f64 = text.parse().unwrap();
            prop_assert_eq!(number(text.as_bytes()).map(f64::to_bits), Some(expected.to_bits()), "{}", text);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(5000))]

        /// Whatever the characters of a number, and however many, the standard parser's reading.
        #[test]
        fn any_number_text_reads_as_the_standard_parser_reads_it(
            text in prop_oneof!["[-+.0-9]{0,20}", "[-+]?[0-9]{0,9}([.][0-9]{0,9})?"],
        ) {
            let expected = text.parse::<f64>().ok().map(f64::to_bits);
            prop_assert_eq!(number(text.as_bytes()).map(f64::to_bits), expected, "{}", text);
        }
    }

    proptest! {
        /// A word said to lie within bounds from its whole part does, as the standard parser reads
        /// it; and two words are the same words exactly when their bytes are.
        #[test]
        fn a_word_surely_within_bounds_is_within_them(
            text in prop_oneof!["[-+]?[0-9]{1,4}([.][0-9]{0,5})?", "[-+.0-9]{0,12}"],
            lo in -2000.0f64..2000.0, width in 0.0f64..3000.0, other in "[-+.0-9]{0,17}",
        ) {
            let hi = lo + width;
            if surely_within(text.as_bytes(), lo, hi) {
                let v: f64 = text.parse().unwrap();
                prop_assert!(lo <= v && v <= hi, "{} in {}..={}", text, lo, hi);
            }
            prop_assert_eq!(same_word(text.as_bytes(), other.as_bytes()), text == other);
            prop_assert!(same_word(text.as_bytes(), text.clone().as_bytes()));
        }
    }

    #[test]
    fn a_words_whole_part_tells_where_it_lies_only_clear_of_the_bounds() {
        assert!(surely_within(b"110.494", 100.0, 130.0));
        assert!(surely_within(b"-12.5", -13.0, 0.0));
        assert!(!surely_within(b"-12.5", -12.9, 0.0), "-12.5 lies within, but -12 alone cannot tell");
        assert!(!surely_within(b"129.5", 100.0, 129.9));
        assert!(!surely_within(b"1.2.3", 0.0, 10.0) && !surely_within(b".5", 0.0, 10.0));
        assert!(!surely_within(b"1e3", 0.0, 1e9), "an exponent is for the parser");
    }

    #[test]
    fn odd_numbers_fall_back_to_the_standard_parser() {
        for text in ["1e3", ".5", "5.", "-.25", "+7", "1234567890123456789.5", "0.000000000000000001"] {
            assert_eq!(number(text.as_bytes()), text.parse().ok(), "{text}");
        }
        assert_eq!(number(b"1.2.3"), None);
        assert_eq!(number(b"-"), None);
    }

    #[test]
    fn lines_keep_their_endings() {
        let file = b"G1 X1\r\nG1 X2\n;last";
        let all: Vec<_> = lines(file).collect();
        assert_eq!(all.len(), 3);
        assert_eq!((all[0].text, all[0].ending(file)), (&b"G1 X1"[..], &b"\r\n"[..]));
        assert_eq!((all[1].text, all[1].ending(file)), (&b"G1 X2"[..], &b"\n"[..]));
        assert_eq!((all[2].text, all[2].ending(file), all[2].end), (&b";last"[..], &b""[..], file.len()));
    }

    #[test]
    fn a_byte_order_mark_line_numbers_and_checksums_are_not_code() {
        let file = b"\xEF\xBB\xBF;FLAVOR:Marlin\nN12 G1 X1.5 E2*71 ; note\nn3 g1 x2\nN G1";
        let all: Vec<_> = lines(file).collect();
        assert_eq!(all[0].comment(), Some(&b"FLAVOR:Marlin"[..]));
        assert_eq!(all[1].code(), b"G1 X1.5 E2");
        assert_eq!(all[2].code(), b"g1 x2");
        assert_eq!(all[3].code(), b"N G1", "an N without digits is left to the reader");
    }

    #[test]
    fn words_read_f64_and_exponents() {
        let w: Vec<_> = words(b"g1 X1e-3 Y-2.5 E1234.56789 ").collect();
        assert_eq!(w, [(b'G', 1.0), (b'X', 0.001), (b'Y', -2.5), (b'E', 1234.56789)]);
        assert_eq!(words(b"M117 Printing").next(), Some((b'M', 117.0)));
    }
}
