//! MeatPack, the G-code blocks' packing of the 15 commonest characters two to a byte.
//!
//! Both directions follow libbgcode's `meatpack.cpp` step for step, so that a block reads here
//! as libbgcode reads it and a block written here reads back there as the text it came from.
//! The packing is lossy by design: G lines lose their spaces (the reader puts one back before
//! each parameter letter), their trailing comments and the case of `e`, `g` and `x`; with plain
//! MeatPack (not its comment-keeping variant) whole comment lines go too.

const SIGNAL: u8 = 0xFF;
const ENABLE_PACKING: u8 = 251;
const DISABLE_PACKING: u8 = 250;
const RESET_ALL: u8 = 249;
const ENABLE_NO_SPACES: u8 = 247;
const DISABLE_NO_SPACES: u8 = 246;
const BOTH_UNPACKABLE: u8 = 0xFF;
const NOT_PACKED: u8 = 0b1111;

/// The packed characters, by their 4-bit code; in no-spaces mode (always, as libbgcode writes)
/// code 11 means `E` rather than a space.
const CODES: [u8; 15] = *b"0123456789. \nGX";

fn code_of(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'.' => Some(10),
        b'E' => Some(11),
        b'\n' => Some(12),
        b'G' => Some(13),
        b'X' => Some(14),
        _ => None,
    }
}

/// The parameter letters before which the reader puts back a space in a G line.
fn is_g_parameter(c: u8) -> bool {
    b"XYZEFIJRSGPWHCA".contains(&c)
}

/// The unpacker's state between bytes.
#[derive(Default)]
struct Unpacker {
    unpacking: bool,
    no_spaces: bool,
    full_chars_due: usize,
    held: u8,
    out: [u8; 4],
    count: usize,
}

impl Unpacker {
    fn put(&mut self, c: u8) {
        self.out[self.count] = c;
        self.count += 1;
    }

    fn char_of(&self, code: u8) -> u8 {
        if code == 11 && self.no_spaces { b'E' } else { CODES[code as usize] }
    }

    /// At most two characters a call, and two calls a byte: `out` never fills.
    fn receive(&mut self, c: u8) {
        if !self.unpacking {
            self.put(c);
        } else if self.full_chars_due > 0 {
            self.put(c);
            if self.held > 0 {
                self.put(self.held);
                self.held = 0;
            }
            self.full_chars_due -= 1;
        } else {
            let first_full = c & 0x0F == NOT_PACKED;
            let second_full = c >> 4 == NOT_PACKED;
            if first_full {
                self.full_chars_due += if second_full { 2 } else { 1 };
                if !second_full {
                    self.held = self.char_of(c >> 4);
                }
            } else {
                let first = self.char_of(c & 0x0F);
                self.put(first);
                if first != b'\n' {
                    if second_full {
                        self.full_chars_due += 1;
                    } else {
                        self.put(self.char_of(c >> 4));
                    }
                }
            }
        }
    }
}

/// Unpacks a block's bytes into its text.
pub fn decode(packed: &[u8]) -> Vec<u8> {
    let mut text = Vec::with_capacity(packed.len() * 2);
    let mut unpacker = Unpacker::default();
    let mut command_active = false;
    let mut signals = 0;
    let mut in_g_line = false;
    for &byte in packed {
        unpacker.count = 0;
        if byte == SIGNAL {
            if signals > 0 {
                command_active = true;
                signals = 0;
            } else {
                signals += 1;
            }
        } else if command_active {
            match byte {
                ENABLE_PACKING => unpacker.unpacking = true,
                DISABLE_PACKING | RESET_ALL => unpacker.unpacking = false,
                ENABLE_NO_SPACES => unpacker.no_spaces = true,
                DISABLE_NO_SPACES => unpacker.no_spaces = false,
                _ => {}
            }
            command_active = false;
        } else {
            if signals > 0 {
                unpacker.receive(SIGNAL);
                signals = 0;
            }
            unpacker.receive(byte);
        }
        for &c in &unpacker.out[..unpacker.count] {
            let last = text.last().copied();
            let starts_g_line = c == b'G' && last.is_none_or(|l| l == b'\n');
            if starts_g_line {
                in_g_line = true;
            } else if c == b'\n' {
                in_g_line = false;
            }
            if !starts_g_line && in_g_line && last != Some(b' ') && is_g_parameter(c) {
                text.push(b' ');
            }
            if c != b'\n' || text.last().is_none_or(|&l| l != b'\n') {
                text.push(c);
            }
        }
    }
    text
}

/// Packs a block's text; `keep_comments` is the comment-keeping variant PrusaSlicer writes.
pub fn encode(text: &[u8], keep_comments: bool) -> Vec<u8> {
    let mut packed = Vec::with_capacity(text.len() * 2 / 3);
    let command = |packed: &mut Vec<u8>, c: u8| packed.extend_from_slice(&[SIGNAL, SIGNAL, c]);
    command(&mut packed, ENABLE_PACKING);
    command(&mut packed, ENABLE_NO_SPACES);
    let mut packing = true;
    for line in text.split_inclusive(|&b| b == b'\n') {
        if keep_comments && line[0] == b';' {
            if packing {
                command(&mut packed, DISABLE_PACKING);
                packing = false;
            }
            packed.extend_from_slice(line);
            continue;
        }
        if matches!(line[0], b';' | b'\n' | b'\r') || line.len() < 2 {
            continue;
        }
        let code = line.iter().position(|&b| b == b';').map_or(line, |at| &line[..at]);
        let code = trim(code);
        if code.is_empty() {
            continue;
        }
        let mut code = unified(code);
        if code.last() != Some(&b'\n') {
            code.push(b'\n');
        }
        if !packing {
            command(&mut packed, ENABLE_PACKING);
            packing = true;
        }
        for pair in code.chunks(2) {
            let (a, b) = (pair[0], pair.get(1).copied().unwrap_or(b'\n'));
            match (code_of(a), code_of(b)) {
                (Some(ca), Some(cb)) => packed.push(cb << 4 | ca),
                (Some(ca), None) => packed.extend_from_slice(&[NOT_PACKED << 4 | ca, b]),
                (None, Some(cb)) => packed.extend_from_slice(&[cb << 4 | NOT_PACKED, a]),
                (None, None) => packed.extend_from_slice(&[BOTH_UNPACKABLE, a, b]),
            }
        }
    }
    if !keep_comments {
        command(&mut packed, RESET_ALL);
    }
    packed
}

/// Spaces and tabs off both ends, as libbgcode trims (a `\r` stays).
fn trim(text: &[u8]) -> &[u8] {
    let blank = |b: &u8| *b == b' ' || *b == b'\t';
    let start = text.iter().position(|b| !blank(b)).unwrap_or(text.len());
    let end = text.iter().rposition(|b| !blank(b)).map_or(start, |e| e + 1);
    &text[start..end.max(start)]
}

/// A G line (a `G` then a digit anywhere in it) with its spaces dropped, `e`, `g` and `x`
/// upper-cased, and a `*` checksum recomputed; any other line as it is.
fn unified(line: &[u8]) -> Vec<u8> {
    let is_g_line = line.iter().position(|&b| b == b'G').is_some_and(|g| line.get(g + 1).is_some_and(u8::is_ascii_digit));
    if !is_g_line {
        return line.to_vec();
    }
    let mut result: Vec<u8> = line
        .iter()
        .filter(|&&b| b != b' ')
        .map(|&b| match b {
            b'e' => b'E',
            b'x' => b'X',
            b'g' => b'G',
            other => other,
        })
        .collect();
    if result.contains(&b'*') {
        result.retain(|&b| b != b'*');
        let checksum = result.iter().fold(0u8, |sum, &b| sum ^ b);
        result.push(b'*');
        result.extend_from_slice(checksum.to_string().as_bytes());
    }
    result.push(b'\n');
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn g_lines_come_back_with_a_space_before_each_parameter() {
        let text = b"G1 X10.5 Y-3 E0.04\nM104 S200\n;TYPE:External perimeter\nG1 F1800 ; slow\n";
        let packed = encode(text, true);
        assert!(packed.len() < text.len());
        assert_eq!(decode(&packed), b"G1 X10.5 Y-3 E0.04\nM104 S200\n;TYPE:External perimeter\nG1 F1800\n");
    }

    #[test]
    fn plain_meatpack_drops_comment_lines() {
        let packed = encode(b";LAYER_CHANGE\nG1 Z0.2\n", false);
        assert_eq!(decode(&packed), b"G1 Z0.2\n");
    }
}
