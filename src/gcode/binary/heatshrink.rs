//! Heatshrink, the compression of the G-code blocks PrusaSlicer writes (window 2¹² or 2¹¹,
//! lookahead 2⁴): LZSS, a flag bit before each literal byte or back-reference.
//!
//! The `heatshrink` crate is too slow for whole prints (docs/design.md): its decoder reads a
//! bit at a time through a state machine, a third of this one's speed, and its encoder tries
//! every position of the window for every byte. Its streams and these decode each other (the
//! tests), and libbgcode's C heatshrink reads these (tests/binary_gcode.rs).

/// The stream's bits, most significant first, as the C heatshrink writes them.
struct Bits<'a> {
    data: &'a [u8],
    next: usize,
    buffer: u64,
    held: u32,
}

impl Bits<'_> {
    /// Tops the buffer up to at least 32 bits, four bytes at a time while there are four.
    #[inline(always)]
    fn refill(&mut self) {
        if self.held >= 32 {
            return;
        }
        if let Some(four) = self.data.get(self.next..self.next + 4) {
            let word = u32::from_be_bytes([four[0], four[1], four[2], four[3]]);
            self.buffer = self.buffer << 32 | u64::from(word);
            self.next += 4;
            self.held += 32;
        } else {
            while self.held <= 56 {
                let Some(&byte) = self.data.get(self.next) else { break };
                self.buffer = self.buffer << 8 | u64::from(byte);
                self.next += 1;
                self.held += 8;
            }
        }
    }

    #[inline(always)]
    fn take(&mut self, count: u32) -> Option<usize> {
        if self.held < count {
            return None;
        }
        self.held -= count;
        Some((self.buffer >> self.held) as usize & ((1 << count) - 1))
    }
}

/// `data` decompressed into `out`, if it makes exactly `size` bytes. The stream ends where its
/// bits run out inside a literal or a back-reference (the last byte's padding); a
/// back-reference before the start reads zeros, as the C decoder's empty window holds.
pub fn decode(data: &[u8], window_bits: u32, lookahead_bits: u32, size: usize, out: &mut Vec<u8>) -> bool {
    out.clear();
    out.reserve(size);
    let mut bits = Bits { data, next: 0, buffer: 0, held: 0 };
    loop {
        // A symbol is at most 1 + 12 + 4 bits: one top-up a symbol.
        bits.refill();
        let Some(tag) = bits.take(1) else { break };
        if tag == 1 {
            let Some(byte) = bits.take(8) else { break };
            if out.len() == size {
                return false;
            }
            out.push(byte as u8);
        } else {
            let Some(index) = bits.take(window_bits) else { break };
            let Some(count) = bits.take(lookahead_bits) else { break };
            let (offset, count) = (index + 1, count + 1);
            if out.len() + count > size {
                return false;
            }
            if offset >= count && offset <= out.len() {
                let from = out.len() - offset;
                out.extend_from_within(from..from + count);
            } else {
                // Overlapping its own output (a run), or reaching before the start.
                for _ in 0..count {
                    let byte = if offset > out.len() { 0 } else { out[out.len() - offset] };
                    out.push(byte);
                }
            }
        }
    }
    out.len() == size
}

/// Bits, most significant first, packed into bytes; the last byte padded with zeros.
struct BitWriter {
    out: Vec<u8>,
    buffer: u64,
    held: u32,
}

impl BitWriter {
    #[inline(always)]
    fn put(&mut self, value: usize, count: u32) {
        self.buffer = self.buffer << count | value as u64;
        self.held += count;
        while self.held >= 8 {
            self.held -= 8;
            self.out.push((self.buffer >> self.held) as u8);
        }
    }

    fn finish(mut self) -> Vec<u8> {
        if self.held > 0 {
            self.out.push((self.buffer << (8 - self.held)) as u8);
        }
        self.out
    }
}

const HASH_BITS: u32 = 13;
/// How many earlier places with the same three bytes are tried for a match.
const CHAIN_DEPTH: usize = 48;

/// `data` compressed: the longest match among the last few places its next three bytes were
/// seen (a hash chain, as zlib's), taken greedily where it is longer than two bytes, since a
/// back-reference costs 17 bits.
pub fn encode(data: &[u8], window_bits: u32, lookahead_bits: u32) -> Vec<u8> {
    let (window, longest) = (1usize << window_bits, 1usize << lookahead_bits);
    let hash = |i: usize| {
        let key = u32::from(data[i]) << 16 | u32::from(data[i + 1]) << 8 | u32::from(data[i + 2]);
        (key.wrapping_mul(2_654_435_761) >> (32 - HASH_BITS)) as usize
    };
    let mut head = vec![usize::MAX; 1 << HASH_BITS];
    let mut earlier = vec![usize::MAX; data.len()];
    let mut bits = BitWriter { out: Vec::with_capacity(data.len() / 2 + 8), buffer: 0, held: 0 };
    let mut i = 0;
    while i < data.len() {
        let (mut offset, mut length) = (0, 0);
        if i + 2 < data.len() {
            let reach = longest.min(data.len() - i);
            let mut candidate = head[hash(i)];
            for _ in 0..CHAIN_DEPTH {
                if candidate == usize::MAX || i - candidate > window {
                    break;
                }
                let same = data[candidate..].iter().zip(&data[i..i + reach]).take_while(|(a, b)| a == b).count();
                if same > length {
                    (offset, length) = (i - candidate, same);
                    if same == reach {
                        break;
                    }
                }
                candidate = earlier[candidate];
            }
        }
        if length < 3 {
            bits.put(0x100 | data[i] as usize, 9);
            length = 1;
        } else {
            bits.put(0, 1);
            bits.put(offset - 1, window_bits);
            bits.put(length - 1, lookahead_bits);
        }
        let indexed = (i + length).min(data.len().saturating_sub(2));
        for (j, before) in earlier.iter_mut().enumerate().take(indexed).skip(i) {
            let h = hash(j);
            *before = head[h];
            head[h] = j;
        }
        i += length;
    }
    bits.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_crate_reads_what_this_encoder_writes() {
        let text = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/lattice_prusa.gcode")).unwrap();
        for window in [11, 12] {
            let packed = encode(&text, window, 4);
            assert!(packed.len() < text.len() / 2, "{} of {}", packed.len(), text.len());
            let config = ::heatshrink::Config::new(window as u8, 4).unwrap();
            let mut out = vec![0; text.len() + 1];
            assert_eq!(::heatshrink::decode(&packed, &mut out, &config).unwrap(), &text[..]);
            let mut out = Vec::new();
            assert!(decode(&packed, window, 4, text.len(), &mut out));
            assert_eq!(out, text);
        }
    }

    #[test]
    fn it_reads_what_the_crates_encoder_writes() {
        let text = b"G1 X10.5 Y20.25 E0.0412\nG1 X10.5 Y21.25 E0.0824\nG1 X11.5 Y21.25 E0.1236\n".repeat(40);
        for window in [11, 12] {
            let config = ::heatshrink::Config::new(window, 4).unwrap();
            let mut packed = vec![0; text.len() * 2];
            let packed = ::heatshrink::encode(&text, &mut packed, &config).unwrap();
            assert!(packed.len() < text.len() / 4);
            let mut out = Vec::new();
            assert!(decode(packed, window as u32, 4, text.len(), &mut out));
            assert_eq!(out, text);
            assert!(!decode(packed, window as u32, 4, text.len() - 1, &mut out), "more than declared");
        }
    }
}
