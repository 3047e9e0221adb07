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
const G_PARAMETER: [bool; 256] = {
    let mut table = [false; 256];
    let letters = b"XYZEFIJRSGPWHCA";
    let mut i = 0;
    while i < letters.len() {
        table[letters[i] as usize] = true;
        i += 1;
    }
    table
};

/// What a packed byte gives when no full character is due: up to two characters, how many full
/// characters follow, and the packed one held back until they have come.
#[derive(Clone, Copy, Default)]
struct Unpacked {
    chars: [u8; 2],
    count: u8,
    full_due: u8,
    held: u8,
}

const fn char_of(code: usize, no_spaces: usize) -> u8 {
    if code == 11 && no_spaces == 1 { b'E' } else { CODES[code] }
}

/// `UNPACKED[no_spaces][byte]`.
const UNPACKED: [[Unpacked; 256]; 2] = {
    let mut table = [[Unpacked { chars: [0; 2], count: 0, full_due: 0, held: 0 }; 256]; 2];
    let mut mode = 0;
    while mode < 2 {
        let mut byte = 0;
        while byte < 256 {
            let (low, high) = (byte & 0x0F, byte >> 4);
            let entry = &mut table[mode][byte];
            if low == NOT_PACKED as usize {
                entry.full_due = if high == NOT_PACKED as usize { 2 } else { 1 };
                if high != NOT_PACKED as usize {
                    entry.held = char_of(high, mode);
                }
            } else {
                entry.chars[0] = char_of(low, mode);
                entry.count = 1;
                if entry.chars[0] != b'\n' {
                    if high == NOT_PACKED as usize {
                        entry.full_due = 1;
                    } else {
                        entry.chars[1] = char_of(high, mode);
                        entry.count = 2;
                    }
                }
            }
            byte += 1;
        }
        mode += 1;
    }
    table
};

/// The unpacker between bytes.
struct Unpacker {
    out: Vec<u8>,
    len: usize,
    unpacking: bool,
    no_spaces: bool,
    full_due: usize,
    held: u8,
}

impl Unpacker {
    #[inline(always)]
    fn put(&mut self, c: u8) {
        self.out[self.len] = c;
        self.len += 1;
    }

    #[inline(always)]
    fn receive(&mut self, c: u8) {
        if !self.unpacking {
            self.put(c);
        } else if self.full_due > 0 {
            self.put(c);
            if self.held > 0 {
                self.put(self.held);
                self.held = 0;
            }
            self.full_due -= 1;
        } else {
            let entry = UNPACKED[usize::from(self.no_spaces)][c as usize];
            self.out[self.len..self.len + 2].copy_from_slice(&entry.chars);
            self.len += entry.count as usize;
            self.full_due += entry.full_due as usize;
            if entry.held > 0 {
                self.held = entry.held;
            }
        }
    }
}

/// Unpacks a block's bytes into `out`: the characters they stand for, before libbgcode's
/// touches to its lines (`converted_lines`).
pub fn unpack(packed: &[u8], out: &mut Vec<u8>) {
    // Each byte unpacks to at most two characters, and with a signal byte held from before it,
    // four. The buffer is the caller's, kept from block to block: a fresh one of this size a
    // block is a fresh mapping, and its page faults, each time.
    let mut buffer = std::mem::take(out);
    buffer.resize(packed.len() * 4 + 8, 0);
    let mut u = Unpacker { out: buffer, len: 0, unpacking: false, no_spaces: false, full_due: 0, held: 0 };
    let mut command_active = false;
    let mut signal_seen = false;
    let mut i = 0;
    while i < packed.len() {
        // The common case first: two packed characters a byte, nothing pending.
        if u.unpacking && u.full_due == 0 && !signal_seen && !command_active {
            let table = &UNPACKED[usize::from(u.no_spaces)];
            while let Some(&byte) = packed.get(i) {
                let entry = table[byte as usize];
                if entry.count != 2 {
                    break;
                }
                u.out[u.len..u.len + 2].copy_from_slice(&entry.chars);
                u.len += 2;
                i += 1;
            }
            if i == packed.len() {
                break;
            }
        }
        let byte = packed[i];
        i += 1;
        if byte == SIGNAL {
            if signal_seen {
                command_active = true;
            }
            signal_seen = !signal_seen;
        } else if command_active {
            match byte {
                ENABLE_PACKING => u.unpacking = true,
                DISABLE_PACKING | RESET_ALL => u.unpacking = false,
                ENABLE_NO_SPACES => u.no_spaces = true,
                DISABLE_NO_SPACES => u.no_spaces = false,
                _ => {}
            }
            command_active = false;
        } else {
            if signal_seen {
                u.receive(SIGNAL);
                signal_seen = false;
            }
            u.receive(byte);
        }
    }
    u.out.truncate(u.len);
    *out = u.out;
}

/// A G-code block's text as libbgcode's converter writes it: without the lines that hold
/// nothing but blanks or an empty comment, and, for MeatPack (`g_spaces`), with a space put back
/// before each parameter of a G line (a line that starts with `G`) where there is none.
pub fn converted_lines(text: &[u8], g_spaces: bool, scratch: &mut Vec<u8>) -> Vec<u8> {
    // At most a space before every other character, and a newline at the end; written into the
    // caller's buffer (a fresh one this size a block is a fresh mapping each time), then copied
    // out at its size.
    let out = scratch;
    if out.len() < text.len() * 2 + 1 {
        out.resize(text.len() * 2 + 1, 0);
    }
    let mut len = 0;
    let mut start = 0;
    let ends = memchr::memchr_iter(b'\n', text).chain(std::iter::once(text.len()));
    for end in ends {
        let line = &text[start..end];
        start = end + 1;
        let blank = |b: &u8| *b == b' ' || *b == b'\t';
        let empty = match line.first() {
            None => true,
            Some(b' ' | b'\t' | b';') => match line.iter().position(|b| !blank(b)) {
                None => true,
                Some(first) => line[first] == b';' && line[first + 1..].iter().all(blank),
            },
            Some(_) => false,
        };
        if empty {
            continue;
        }
        if g_spaces && line[0] == b'G' {
            out[len] = b'G';
            len += 1;
            let mut previous = b'G';
            for &c in &line[1..] {
                // Digits, points and signs, the most of a G line, sort below every letter.
                if c >= b'A' && G_PARAMETER[c as usize] && previous != b' ' {
                    out[len] = b' ';
                    len += 1;
                }
                out[len] = c;
                len += 1;
                previous = c;
            }
        } else {
            out[len..len + line.len()].copy_from_slice(line);
            len += line.len();
        }
        out[len] = b'\n';
        len += 1;
    }
    out[..len].to_vec()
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
    let is_g_line =
        line.iter().position(|&b| b == b'G').is_some_and(|g| line.get(g + 1).is_some_and(u8::is_ascii_digit));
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
        let mut text = Vec::new();
        unpack(&packed, &mut text);
        let text = converted_lines(&text, true, &mut Vec::new());
        assert_eq!(text, b"G1 X10.5 Y-3 E0.04\nM104 S200\n;TYPE:External perimeter\nG1 F1800\n");
    }

    #[test]
    fn plain_meatpack_drops_comment_lines() {
        let packed = encode(b";LAYER_CHANGE\nG1 Z0.2\n", false);
        let mut text = Vec::new();
        unpack(&packed, &mut text);
        assert_eq!(converted_lines(&text, true, &mut Vec::new()), b"G1 Z0.2\n");
    }
}
