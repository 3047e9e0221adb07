//! The file's framing: its header, and blocks with their header, parameters, data and CRC32,
//! as libbgcode's `doc/specifications.md` lays them out.

use super::BinaryError;
use super::meatpack;
use rayon::prelude::*;
use std::io::{Read, Write};
use std::ops::Range;

pub const MAGIC: &[u8; 4] = b"GCDE";
const VERSION: u32 = 1;
pub const FILE_HEADER_LEN: usize = 10;

/// No block of G-code holds more text than this (libbgcode's cache).
const MAX_GCODE_BLOCK_TEXT: usize = 65536;
/// The most a block may claim uncompressed: far above what libbgcode writes (64 KiB of G-code a
/// block; metadata and thumbnails of some hundred KiB), so that a damaged size is refused before
/// anything is allocated for it.
const MAX_BLOCK_SIZE: usize = 64 << 20;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    FileMetadata,
    Gcode,
    SlicerMetadata,
    PrinterMetadata,
    PrintMetadata,
    Thumbnail,
}

impl Kind {
    fn from_u16(n: u16) -> Option<Self> {
        Some(match n {
            0 => Kind::FileMetadata,
            1 => Kind::Gcode,
            2 => Kind::SlicerMetadata,
            3 => Kind::PrinterMetadata,
            4 => Kind::PrintMetadata,
            5 => Kind::Thumbnail,
            _ => return None,
        })
    }

    fn code(self) -> u16 {
        match self {
            Kind::FileMetadata => 0,
            Kind::Gcode => 1,
            Kind::SlicerMetadata => 2,
            Kind::PrinterMetadata => 3,
            Kind::PrintMetadata => 4,
            Kind::Thumbnail => 5,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Kind::FileMetadata => "file metadata",
            Kind::Gcode => "G-code",
            Kind::SlicerMetadata => "slicer metadata",
            Kind::PrinterMetadata => "printer metadata",
            Kind::PrintMetadata => "print metadata",
            Kind::Thumbnail => "thumbnail",
        }
    }

    /// The bytes of parameters between the block's header and its data.
    fn params_len(self) -> usize {
        if self == Kind::Thumbnail { 6 } else { 2 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    None,
    Deflate,
    Heatshrink11,
    Heatshrink12,
}

impl Compression {
    fn from_u16(n: u16) -> Option<Self> {
        Some(match n {
            0 => Compression::None,
            1 => Compression::Deflate,
            2 => Compression::Heatshrink11,
            3 => Compression::Heatshrink12,
            _ => return None,
        })
    }

    fn code(self) -> u16 {
        match self {
            Compression::None => 0,
            Compression::Deflate => 1,
            Compression::Heatshrink11 => 2,
            Compression::Heatshrink12 => 3,
        }
    }

    fn compress(self, data: &[u8]) -> Vec<u8> {
        match self {
            Compression::None => data.to_vec(),
            Compression::Deflate => {
                let mut encoder = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
                encoder
                    .write_all(data)
                    .and_then(|()| encoder.finish())
                    .unwrap_or_else(|_| unreachable!("a Vec takes every write"))
            }
            Compression::Heatshrink11 => super::heatshrink::encode(data, 11, 4),
            Compression::Heatshrink12 => super::heatshrink::encode(data, 12, 4),
        }
    }

    /// The most `stored` bytes can give uncompressed: deflate's limit is 1032:1, heatshrink's
    /// 16 bytes from a back-reference's 17 bits.
    fn most_from(self, stored: usize) -> usize {
        match self {
            Compression::None => stored,
            Compression::Deflate => stored.saturating_mul(1032) + 64,
            Compression::Heatshrink11 | Compression::Heatshrink12 => stored.saturating_mul(8) + 16,
        }
    }

    /// `data` decompressed into `out`, if it makes exactly `size` bytes.
    fn decompress(self, data: &[u8], size: usize, out: &mut Vec<u8>) -> bool {
        out.clear();
        match self {
            Compression::None => out.extend_from_slice(data),
            Compression::Deflate => {
                let read = flate2::read::ZlibDecoder::new(data).take(size as u64 + 1).read_to_end(out);
                if read.is_err() {
                    return false;
                }
            }
            Compression::Heatshrink11 => return super::heatshrink::decode(data, 11, 4, size, out),
            Compression::Heatshrink12 => return super::heatshrink::decode(data, 12, 4, size, out),
        }
        out.len() == size
    }
}

/// One block as it lies in the file.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    pub kind: Kind,
    pub compression: Compression,
    /// The G-code's or the metadata's encoding, or a thumbnail's format, width and height.
    pub params: Vec<u8>,
    /// Where the block lies in the file, checksum included.
    pub bytes: Range<usize>,
    /// Where its stored (perhaps compressed) data lies.
    stored: Range<usize>,
    /// The size of its data uncompressed (still MeatPacked, for G-code).
    size: usize,
}

impl Block {
    pub fn encoding(&self) -> u16 {
        u16::from_le_bytes([self.params[0], self.params[1]])
    }

    /// Its data, uncompressed (still MeatPacked, for G-code): in the file, or in `scratch`.
    pub fn data<'a>(&self, file: &'a [u8], scratch: &'a mut Vec<u8>) -> Result<&'a [u8], BinaryError> {
        let stored = &file[self.stored.clone()];
        if self.compression == Compression::None {
            return Ok(stored);
        }
        match self.compression.decompress(stored, self.size, scratch) {
            true => Ok(scratch),
            false => Err(BinaryError::Decompress { at: self.bytes.start, what: self.kind.name() }),
        }
    }
}

fn u16_at(file: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([file[at], file[at + 1]])
}

fn u32_at(file: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([file[at], file[at + 1], file[at + 2], file[at + 3]])
}

/// Whether blocks carry a CRC32.
pub fn read_header(file: &[u8]) -> Result<bool, BinaryError> {
    if file.len() < FILE_HEADER_LEN {
        return Err(BinaryError::Truncated { at: file.len(), what: "the file header".into() });
    }
    if &file[..4] != MAGIC {
        return Err(BinaryError::NotBinary);
    }
    let version = u32_at(file, 4);
    if version != VERSION {
        return Err(BinaryError::Version(version));
    }
    match u16_at(file, 8) {
        0 => Ok(false),
        1 => Ok(true),
        other => Err(BinaryError::ChecksumType(other)),
    }
}

/// The block that starts at `at`, its checksum verified; its data is left compressed.
pub fn read_block(file: &[u8], at: usize, checksummed: bool) -> Result<Block, BinaryError> {
    let truncated = |what: &str| BinaryError::Truncated { at, what: what.into() };
    if file.len() - at < 8 {
        return Err(truncated("a block header"));
    }
    let kind = Kind::from_u16(u16_at(file, at)).ok_or(BinaryError::BlockType { at, code: u16_at(file, at) })?;
    let compression = Compression::from_u16(u16_at(file, at + 2))
        .ok_or(BinaryError::Compression { at, code: u16_at(file, at + 2) })?;
    let size = u32_at(file, at + 4) as usize;
    let mut header_len = 8;
    let stored = if compression == Compression::None {
        size
    } else {
        if file.len() - at < 12 {
            return Err(truncated("a block header"));
        }
        header_len = 12;
        u32_at(file, at + 8) as usize
    };
    let params_at = at + header_len;
    let data_at = params_at + kind.params_len();
    let end = data_at + stored + if checksummed { 4 } else { 0 };
    if end > file.len() {
        return Err(BinaryError::Truncated { at, what: format!("a {} block of {stored} bytes", kind.name()) });
    }
    if size > compression.most_from(stored).min(MAX_BLOCK_SIZE) {
        return Err(BinaryError::Size { at, what: kind.name(), size, stored });
    }
    if checksummed {
        let crc = crc32fast::hash(&file[at..end - 4]);
        if crc != u32_at(file, end - 4) {
            return Err(BinaryError::Checksum { at, what: kind.name() });
        }
    }
    let params = file[params_at..data_at].to_vec();
    Ok(Block { kind, compression, params, bytes: at..end, stored: data_at..data_at + stored, size })
}

/// A block's bytes: header, parameters, `data` compressed, and its CRC32 if `checksummed`.
pub fn write_block(kind: Kind, compression: Compression, params: &[u8], data: &[u8], checksummed: bool) -> Vec<u8> {
    let stored = compression.compress(data);
    let mut out = Vec::with_capacity(stored.len() + 24);
    out.extend_from_slice(&kind.code().to_le_bytes());
    out.extend_from_slice(&compression.code().to_le_bytes());
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    if compression != Compression::None {
        out.extend_from_slice(&(stored.len() as u32).to_le_bytes());
    }
    out.extend_from_slice(params);
    out.extend_from_slice(&stored);
    if checksummed {
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
    }
    out
}

/// G-code text as libbgcode cuts it into blocks (whole lines, as many as fit in 64 KiB), each
/// encoded and compressed, on every core.
pub fn gcode_blocks(text: &[u8], compression: Compression, encoding: GcodeEncoding, checksummed: bool) -> Vec<Vec<u8>> {
    let mut chunks = Vec::new();
    let (mut start, mut at) = (0, 0);
    for line in text.split_inclusive(|&b| b == b'\n') {
        if at + line.len() - start > MAX_GCODE_BLOCK_TEXT && at > start {
            chunks.push(start..at);
            start = at;
        }
        at += line.len();
    }
    if at > start {
        chunks.push(start..at);
    }
    let params = encoding.code().to_le_bytes();
    chunks
        .into_par_iter()
        .map(|chunk| write_block(Kind::Gcode, compression, &params, &encoding.encode(&text[chunk]), checksummed))
        .collect()
}

/// The file header of a file whose blocks carry a CRC32 if `checksummed`.
pub fn file_header(checksummed: bool) -> [u8; FILE_HEADER_LEN] {
    let mut header = [0; FILE_HEADER_LEN];
    header[..4].copy_from_slice(MAGIC);
    header[4..8].copy_from_slice(&VERSION.to_le_bytes());
    header[8..].copy_from_slice(&u16::from(checksummed).to_le_bytes());
    header
}

/// The G-code encodings, by their parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GcodeEncoding {
    None,
    MeatPack,
    MeatPackComments,
}

impl GcodeEncoding {
    pub fn from_u16(n: u16) -> Option<Self> {
        Some(match n {
            0 => GcodeEncoding::None,
            1 => GcodeEncoding::MeatPack,
            2 => GcodeEncoding::MeatPackComments,
            _ => return None,
        })
    }

    fn code(self) -> u16 {
        match self {
            GcodeEncoding::None => 0,
            GcodeEncoding::MeatPack => 1,
            GcodeEncoding::MeatPackComments => 2,
        }
    }

    /// A block's text as libbgcode's converter writes it, by way of the `scratch` buffers.
    pub fn decode(self, data: &[u8], [unpacked, lines]: [&mut Vec<u8>; 2]) -> Vec<u8> {
        match self {
            GcodeEncoding::None => meatpack::converted_lines(data, false, lines),
            GcodeEncoding::MeatPack | GcodeEncoding::MeatPackComments => {
                meatpack::unpack(data, unpacked);
                meatpack::converted_lines(unpacked, true, lines)
            }
        }
    }

    pub fn encode(self, text: &[u8]) -> Vec<u8> {
        match self {
            GcodeEncoding::None => text.to_vec(),
            GcodeEncoding::MeatPack => meatpack::encode(text, false),
            GcodeEncoding::MeatPackComments => meatpack::encode(text, true),
        }
    }
}
