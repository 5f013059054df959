//! Seeded, structure-aware mutation of protobuf encodings: a small RNG, the protobuf wire
//! format as a tree (so an edit deep inside a message keeps every enclosing length right), and
//! the mutations the fuzzers apply. Standard library only: the server's fuzz test
//! (`tests/e2e/tests/fuzz_server.rs`) includes this file too.
#![allow(dead_code)]

/// xoshiro256** seeded through splitmix64: the same seed gives the same inputs on every
/// platform and toolchain.
#[derive(Clone, Debug)]
pub struct Rng {
    s: [u64; 4],
}

/// splitmix64's finaliser: a well-mixed 64-bit function of `x`.
pub fn splitmix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// The seed of input `index` of stream `stream` under run seed `seed` (each input can be
/// regenerated on its own).
pub fn input_seed(seed: u64, stream: u64, index: u64) -> u64 {
    splitmix(splitmix(seed ^ splitmix(stream)) ^ index)
}

impl Rng {
    pub fn new(seed: u64) -> Rng {
        let mut x = seed;
        let mut s = [0u64; 4];
        for v in &mut s {
            x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
            *v = splitmix(x);
        }
        Rng { s }
    }

    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform in `0..n` (0 when `n` is 0).
    pub fn below(&mut self, n: u64) -> u64 {
        ((u128::from(self.next_u64()) * u128::from(n)) >> 64) as u64
    }

    /// Uniform index into a collection of `n` items (0 when empty).
    pub fn index(&mut self, n: usize) -> usize {
        self.below(n as u64) as usize
    }

    /// Uniform in `lo..=hi`.
    pub fn range(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.below(hi - lo + 1)
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64) < p
    }

    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.index(items.len())]
    }

    pub fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next_u64() as u8).collect()
    }

    /// An integer a decoder or a checker may mishandle: 0, ±1 around byte, 16- and 32-bit
    /// edges, all ones, or random.
    pub fn interesting_u64(&mut self) -> u64 {
        const EDGES: [u64; 22] = [
            0,
            1,
            2,
            3,
            4,
            7,
            8,
            16,
            64,
            0x7f,
            0x80,
            0xff,
            0x100,
            0xffff,
            0x1_0000,
            0x7fff_ffff,
            0x8000_0000,
            0xffff_ffff,
            0x1_0000_0000,
            0x7fff_ffff_ffff_ffff,
            0x8000_0000_0000_0000,
            u64::MAX,
        ];
        match self.below(4) {
            0 => self.next_u64(),
            1 => self.next_u64() >> self.below(64),
            _ => *self.pick(&EDGES),
        }
    }

    pub fn interesting_u32(&mut self) -> u32 {
        self.interesting_u64() as u32
    }

    /// A small count most of the time, an edge value sometimes.
    pub fn small_or_edge(&mut self, small: u64) -> u64 {
        if self.chance(0.8) {
            self.below(small + 1)
        } else {
            self.interesting_u64()
        }
    }

    /// A float a checker may mishandle: NaN, ±inf, ±0, subnormal, huge, or an ordinary value.
    pub fn interesting_f32(&mut self) -> f32 {
        const EDGES: [f32; 12] = [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            0.0,
            -0.0,
            1.0,
            -1.0,
            f32::MIN_POSITIVE,
            1e-45,
            f32::MAX,
            f32::MIN,
            f32::EPSILON,
        ];
        match self.below(3) {
            0 => f32::from_bits(self.next_u64() as u32),
            1 => *self.pick(&EDGES),
            _ => (self.next_u64() % 20_000) as f32 / 100.0 - 50.0,
        }
    }

    /// A string: mostly from `good`, else a near miss (case, padding, a cut) or random text
    /// (ASCII, any Unicode, or invalid UTF-8 turned lossy).
    pub fn string_from(&mut self, good: &[&str]) -> String {
        let base = if good.is_empty() {
            String::new()
        } else {
            (*self.pick(good)).to_string()
        };
        match self.below(10) {
            0..=5 => base,
            6 => base.to_uppercase(),
            7 => {
                let cut = self.index(base.len() + 1);
                base.get(..cut).unwrap_or(&base).to_string()
                    + if self.chance(0.5) { " " } else { "" }
            }
            8 => {
                let n = self.small_or_edge(80).min(300) as usize;
                (0..n)
                    .map(|_| char::from(b'a' + (self.below(26) as u8)))
                    .collect()
            }
            _ => {
                let n = self.index(40);
                let bytes = self.bytes(n);
                String::from_utf8_lossy(&bytes).into_owned()
            }
        }
    }
}

/// Hex of `bytes` (what a failure prints to reproduce it).
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Bytes of a hex string.
pub fn unhex(s: &str) -> Option<Vec<u8>> {
    let s = s.trim();
    if !s.len().is_multiple_of(2) {
        return None;
    }
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(s.get(i..i + 2)?, 16).ok())
        .collect()
}

// ---- the protobuf wire format as a tree ----------------------------------------------------

/// A field's value by wire type; a length-delimited value that parses as a message is kept
/// as its fields, so edits inside it re-encode with correct lengths.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Varint(u64),
    I64(u64),
    Len(Vec<u8>),
    Msg(Vec<Field>),
    I32(u32),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    pub tag: u32,
    pub value: Value,
}

/// The largest field number protobuf allows.
pub const MAX_TAG: u32 = (1 << 29) - 1;

fn read_varint(buf: &[u8], at: &mut usize) -> Option<u64> {
    let mut v = 0u64;
    for shift in (0..70).step_by(7) {
        let b = *buf.get(*at)?;
        *at += 1;
        if shift == 63 && b > 1 {
            return None;
        }
        v |= u64::from(b & 0x7f) << shift;
        if b & 0x80 == 0 {
            return Some(v);
        }
    }
    None
}

pub fn write_varint(mut v: u64, out: &mut Vec<u8>) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// The fields of `buf`, if it is a well-formed message (nested up to `depth` levels).
pub fn parse(buf: &[u8], depth: usize) -> Option<Vec<Field>> {
    let mut at = 0;
    let mut fields = Vec::new();
    while at < buf.len() {
        let key = read_varint(buf, &mut at)?;
        let tag = u32::try_from(key >> 3).ok()?;
        if tag == 0 || tag > MAX_TAG {
            return None;
        }
        let value = match key & 7 {
            0 => Value::Varint(read_varint(buf, &mut at)?),
            1 => {
                let b = buf.get(at..at + 8)?;
                at += 8;
                Value::I64(u64::from_le_bytes(b.try_into().ok()?))
            }
            2 => {
                let len = usize::try_from(read_varint(buf, &mut at)?).ok()?;
                let end = at.checked_add(len)?;
                let b = buf.get(at..end)?;
                at = end;
                match (depth > 0 && !b.is_empty())
                    .then(|| parse(b, depth - 1))
                    .flatten()
                {
                    Some(sub) => Value::Msg(sub),
                    None => Value::Len(b.to_vec()),
                }
            }
            5 => {
                let b = buf.get(at..at + 4)?;
                at += 4;
                Value::I32(u32::from_le_bytes(b.try_into().ok()?))
            }
            _ => return None,
        };
        fields.push(Field { tag, value });
    }
    Some(fields)
}

fn body_len(fields: &[Field]) -> usize {
    fields.iter().map(field_len).sum()
}

fn varint_len(v: u64) -> usize {
    (64 - (v | 1).leading_zeros() as usize).div_ceil(7)
}

fn field_len(f: &Field) -> usize {
    let key = varint_len(u64::from(f.tag) << 3);
    key + match &f.value {
        Value::Varint(v) => varint_len(*v),
        Value::I64(_) => 8,
        Value::I32(_) => 4,
        Value::Len(b) => varint_len(b.len() as u64) + b.len(),
        Value::Msg(m) => {
            let n = body_len(m);
            varint_len(n as u64) + n
        }
    }
}

/// Encodes fields (lengths recomputed).
pub fn write(fields: &[Field], out: &mut Vec<u8>) {
    for f in fields {
        let wire = match f.value {
            Value::Varint(_) => 0,
            Value::I64(_) => 1,
            Value::Len(_) | Value::Msg(_) => 2,
            Value::I32(_) => 5,
        };
        write_varint((u64::from(f.tag) << 3) | wire, out);
        match &f.value {
            Value::Varint(v) => write_varint(*v, out),
            Value::I64(v) => out.extend_from_slice(&v.to_le_bytes()),
            Value::I32(v) => out.extend_from_slice(&v.to_le_bytes()),
            Value::Len(b) => {
                write_varint(b.len() as u64, out);
                out.extend_from_slice(b);
            }
            Value::Msg(m) => {
                write_varint(body_len(m) as u64, out);
                write(m, out);
            }
        }
    }
}

pub fn encode(fields: &[Field]) -> Vec<u8> {
    let mut out = Vec::with_capacity(body_len(fields));
    write(fields, &mut out);
    out
}

/// Paths (child indices from the root) of every field, depth first.
fn paths(fields: &[Field], prefix: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
    for (i, f) in fields.iter().enumerate() {
        prefix.push(i);
        out.push(prefix.clone());
        if let Value::Msg(m) = &f.value {
            paths(m, prefix, out);
        }
        prefix.pop();
    }
}

/// The list holding the field at `path` and the field's index in it.
fn parent_mut<'a>(
    fields: &'a mut Vec<Field>,
    path: &[usize],
) -> Option<(&'a mut Vec<Field>, usize)> {
    let (&last, up) = path.split_last()?;
    let mut list = fields;
    for &i in up {
        list = match &mut list.get_mut(i)?.value {
            Value::Msg(m) => m,
            _ => return None,
        };
    }
    (last < list.len()).then_some((list, last))
}

/// Every length prefix in an encoding: `(offset of the prefix, its byte count, the length)`,
/// nested ones included where the payload parses as a message.
pub fn length_prefixes(
    buf: &[u8],
    base: usize,
    depth: usize,
    out: &mut Vec<(usize, usize, usize)>,
) {
    let mut at = 0;
    while at < buf.len() {
        let Some(key) = read_varint(buf, &mut at) else {
            return;
        };
        match key & 7 {
            0 => {
                if read_varint(buf, &mut at).is_none() {
                    return;
                }
            }
            1 => at += 8,
            5 => at += 4,
            2 => {
                let start = at;
                let Some(len) = read_varint(buf, &mut at) else {
                    return;
                };
                let Some(end) = at.checked_add(len as usize).filter(|&e| e <= buf.len()) else {
                    return;
                };
                out.push((base + start, at - start, len as usize));
                if depth > 0 {
                    length_prefixes(&buf[at..end], base + at, depth - 1, out);
                }
                at = end;
            }
            _ => return,
        }
    }
}

// ---- mutations -----------------------------------------------------------------------------

/// How an input was made from its valid encoding.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Class {
    /// The valid encoding, unchanged.
    Valid,
    /// Field-level edits (the encoding stays well-formed protobuf, lengths right).
    Tree,
    /// Byte-level edits (bit flips, inserts, cuts, length fields, splices).
    Bytes,
    /// Both.
    TreeBytes,
    /// Random bytes.
    Noise,
}

impl Class {
    pub const ALL: [Class; 5] = [
        Class::Valid,
        Class::Tree,
        Class::Bytes,
        Class::TreeBytes,
        Class::Noise,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Class::Valid => "valid",
            Class::Tree => "tree",
            Class::Bytes => "bytes",
            Class::TreeBytes => "tree+bytes",
            Class::Noise => "noise",
        }
    }
}

/// One mutated input: its bytes, how it was made and the edits applied (for a failure report).
#[derive(Clone, Debug)]
pub struct Mutant {
    pub bytes: Vec<u8>,
    pub class: Class,
    pub ops: Vec<&'static str>,
}

/// Another valid encoding to splice from, made only when an edit asks for it.
pub struct Donor<'a> {
    make: &'a mut dyn FnMut(&mut Rng) -> Vec<u8>,
    bytes: Option<Vec<u8>>,
    fields: Option<Vec<Field>>,
}

impl<'a> Donor<'a> {
    pub fn new(make: &'a mut dyn FnMut(&mut Rng) -> Vec<u8>) -> Donor<'a> {
        Donor {
            make,
            bytes: None,
            fields: None,
        }
    }

    fn bytes(&mut self, rng: &mut Rng) -> &[u8] {
        if self.bytes.is_none() {
            self.bytes = Some((self.make)(rng));
        }
        self.bytes.as_deref().unwrap_or_default()
    }

    fn fields(&mut self, rng: &mut Rng) -> &[Field] {
        if self.fields.is_none() {
            let parsed = parse(self.bytes(rng), 8).unwrap_or_default();
            self.fields = Some(parsed);
        }
        self.fields.as_deref().unwrap_or_default()
    }
}

/// Bytes to put in a length-delimited field: empty, a few, around 2^k, filled with zeros,
/// ones, a repeated pattern, packed interesting varints or random bytes.
fn new_len_payload(rng: &mut Rng, old: &[u8], max: usize) -> Vec<u8> {
    const LENS: [usize; 14] = [0, 1, 2, 3, 4, 5, 7, 8, 15, 16, 255, 256, 4096, 65_536];
    let n = (*rng.pick(&LENS)).min(max);
    match rng.below(5) {
        0 => vec![0; n],
        1 => vec![0xff; n],
        2 if !old.is_empty() => old.iter().copied().cycle().take(n).collect(),
        3 => {
            let mut out = Vec::new();
            while out.len() < n.min(64) {
                write_varint(rng.interesting_u64(), &mut out);
            }
            out
        }
        _ => rng.bytes(n),
    }
}

/// Applies one field-level edit; returns its name.
fn tree_edit(
    rng: &mut Rng,
    fields: &mut Vec<Field>,
    donor: &mut Donor,
    max: usize,
) -> &'static str {
    let mut all = Vec::new();
    paths(fields, &mut Vec::new(), &mut all);
    if all.is_empty() || rng.chance(0.05) {
        // Add a field at the top: from the donor, or new.
        let from_donor = rng.chance(0.6);
        let donor = donor.fields(rng);
        let f = if from_donor && !donor.is_empty() {
            rng.pick(donor).clone()
        } else {
            Field {
                tag: rng.range(1, 16) as u32,
                value: Value::Varint(rng.interesting_u64()),
            }
        };
        let at = rng.index(fields.len() + 1);
        fields.insert(at, f);
        return "insert_field";
    }
    let path = rng.pick(&all).clone();
    let Some((list, i)) = parent_mut(fields, &path) else {
        return "none";
    };
    let size = field_len(&list[i]);
    match rng.below(14) {
        0 => {
            list.remove(i);
            "delete_field"
        }
        1 | 2 => {
            // Repeated fields blown up (a singular one repeated merges or last-wins).
            let want = *rng.pick(&[1usize, 2, 7, 100, 1000, 10_000]);
            let k = want.min(max / size.max(1)).max(1);
            let f = list[i].clone();
            list.splice(i..i, std::iter::repeat_n(f, k));
            "repeat_field"
        }
        3 => {
            let j = rng.index(list.len());
            list.swap(i, j);
            "swap_fields"
        }
        4 => {
            let f = &mut list[i];
            f.tag = match rng.below(4) {
                0 => f.tag + 1,
                1 => f.tag.saturating_sub(1).max(1),
                2 => rng.range(1, 20) as u32,
                _ => MAX_TAG,
            };
            "change_tag"
        }
        5 => {
            // Change the wire type, keeping something of the value.
            let f = &mut list[i];
            f.value = match &f.value {
                Value::Varint(v) => match rng.below(3) {
                    0 => Value::I32(*v as u32),
                    1 => Value::I64(*v),
                    _ => {
                        let mut b = Vec::new();
                        write_varint(*v, &mut b);
                        Value::Len(b)
                    }
                },
                Value::Len(b) => Value::Varint(b.len() as u64),
                Value::Msg(m) => Value::Varint(m.len() as u64),
                Value::I32(v) => Value::Varint(u64::from(*v)),
                Value::I64(v) => Value::I32(*v as u32),
            };
            "change_wire_type"
        }
        6 => {
            // Splice: a field of another message in its place.
            let donor = donor.fields(rng);
            if donor.is_empty() {
                list.remove(i);
                return "delete_field";
            }
            list[i] = rng.pick(donor).clone();
            "splice_field"
        }
        _ => {
            let f = &mut list[i];
            match &mut f.value {
                Value::Varint(v) => {
                    *v = match rng.below(4) {
                        0 => v.wrapping_add(1),
                        1 => v.wrapping_sub(1),
                        2 => *v ^ (1 << rng.below(64)),
                        _ => rng.interesting_u64(),
                    };
                    "set_varint"
                }
                Value::I32(v) => {
                    *v = if rng.chance(0.5) {
                        rng.interesting_f32().to_bits()
                    } else {
                        rng.interesting_u32()
                    };
                    "set_fixed32"
                }
                Value::I64(v) => {
                    *v = rng.interesting_u64();
                    "set_fixed64"
                }
                Value::Len(b) => {
                    match rng.below(6) {
                        0 => *b = new_len_payload(rng, b, max),
                        1 if !b.is_empty() => {
                            let at = rng.index(b.len());
                            b[at] ^= 1 << rng.below(8);
                        }
                        2 => {
                            let at = rng.index(b.len() + 1);
                            let n = rng.range(1, 8) as usize;
                            let extra = rng.bytes(n);
                            b.splice(at..at, extra);
                        }
                        3 if !b.is_empty() => {
                            let at = rng.index(b.len());
                            let n = (rng.range(1, 8) as usize).min(b.len() - at);
                            b.drain(at..at + n);
                        }
                        4 => {
                            // Append packed varints (a repeated scalar grows).
                            for _ in 0..rng.range(1, 4) {
                                write_varint(rng.interesting_u64(), b);
                            }
                        }
                        _ => b.truncate(rng.index(b.len() + 1)),
                    }
                    "edit_bytes"
                }
                Value::Msg(m) => {
                    match rng.below(3) {
                        0 => m.clear(),
                        1 => m.reverse(),
                        _ => {
                            let mut flat = Vec::new();
                            write(m, &mut flat);
                            f.value = Value::Len(new_len_payload(rng, &flat, max));
                        }
                    }
                    "edit_message"
                }
            }
        }
    }
}

/// Writes `v` as a varint over `buf[at..at + old]` (the old varint's bytes).
fn replace_varint(buf: &mut Vec<u8>, at: usize, old: usize, v: u64) {
    let mut enc = Vec::new();
    write_varint(v, &mut enc);
    buf.splice(at..at + old, enc);
}

/// Applies one byte-level edit; returns its name.
fn byte_edit(rng: &mut Rng, buf: &mut Vec<u8>, donor: &mut Donor) -> &'static str {
    let n = buf.len();
    match rng.below(12) {
        0 | 1 if n > 0 => {
            for _ in 0..rng.range(1, 4) {
                let at = rng.index(n);
                buf[at] ^= 1 << rng.below(8);
            }
            "flip_bits"
        }
        2 if n > 0 => {
            let at = rng.index(n);
            let any = rng.next_u64() as u8;
            buf[at] = *rng.pick(&[0u8, 1, 0x7f, 0x80, 0xff, any]);
            "set_byte"
        }
        3 => {
            let at = rng.index(n + 1);
            let k = rng.range(1, 16) as usize;
            let extra = rng.bytes(k);
            buf.splice(at..at, extra);
            "insert_bytes"
        }
        4 if n > 0 => {
            let at = rng.index(n);
            let k = (rng.range(1, 16) as usize).min(n - at);
            buf.drain(at..at + k);
            "delete_bytes"
        }
        5 => {
            buf.truncate(rng.index(n + 1));
            "truncate"
        }
        6 if n > 0 => {
            let at = rng.index(n);
            let k = (rng.range(1, 64) as usize).min(n - at);
            let chunk = buf[at..at + k].to_vec();
            let to = rng.index(n + 1);
            buf.splice(to..to, chunk);
            "duplicate_range"
        }
        7 | 8 => {
            // A length prefix edited without fixing anything around it.
            let mut prefixes = Vec::new();
            length_prefixes(buf, 0, 6, &mut prefixes);
            if prefixes.is_empty() {
                buf.insert(rng.index(n + 1), 0x0a);
                return "insert_key";
            }
            let &(at, old, len) = rng.pick(&prefixes);
            let v = match rng.below(6) {
                0 => len as u64 + 1,
                1 => (len as u64).saturating_sub(1),
                2 => 0,
                3 => len as u64 + rng.range(2, 1000),
                4 => *rng.pick(&[0x7fff_ffff, 0x8000_0000, 0xffff_ffff, 1 << 40, u64::MAX]),
                _ => rng.interesting_u64(),
            };
            replace_varint(buf, at, old, v);
            "edit_length"
        }
        9 => {
            // A varint somewhere made huge, or overlong (an 11-byte run).
            let at = rng.index(n + 1);
            let run: &[u8] = if rng.chance(0.5) {
                &[0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01]
            } else {
                &[
                    0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x00,
                ]
            };
            let end = (at + rng.index(3)).min(n);
            buf.splice(at..end, run.iter().copied());
            "huge_varint"
        }
        10 => {
            // Splice: a prefix of this message and a suffix of another.
            let cut = rng.index(n + 1);
            let donor = donor.bytes(rng);
            let from = rng.index(donor.len() + 1);
            buf.truncate(cut);
            buf.extend_from_slice(&donor[from..]);
            "splice_bytes"
        }
        11 => {
            // Two messages back to back: protobuf merges them.
            buf.extend_from_slice(donor.bytes(rng));
            "concat"
        }
        _ => {
            buf.clear();
            "clear"
        }
    }
}

/// Makes one input from a valid encoding: unchanged (8 %), random bytes (4 %), or one to
/// three field-level edits (55 %), one or two byte-level edits (20 %), or both (13 %).
/// `donor` makes another valid encoding to splice from; inputs stay at most about `max`
/// bytes.
pub fn mutate(rng: &mut Rng, valid: &[u8], donor: &mut Donor, max: usize) -> Mutant {
    let roll = rng.below(100);
    if roll < 8 {
        return Mutant {
            bytes: valid.to_vec(),
            class: Class::Valid,
            ops: Vec::new(),
        };
    }
    if roll < 12 {
        let n = rng.small_or_edge(512).min(4096) as usize;
        return Mutant {
            bytes: rng.bytes(n),
            class: Class::Noise,
            ops: vec!["random_bytes"],
        };
    }
    let (tree, bytes) = match rng.below(88) {
        0..=54 => (true, false),
        55..=74 => (false, true),
        _ => (true, true),
    };
    let mut ops = Vec::new();
    let mut out = valid.to_vec();
    let mut class = Class::Bytes;
    if tree && let Some(mut fields) = parse(valid, 8) {
        for _ in 0..rng.range(1, 3) {
            ops.push(tree_edit(rng, &mut fields, donor, max));
        }
        out = encode(&fields);
        class = Class::Tree;
    }
    if bytes || ops.is_empty() {
        for _ in 0..rng.range(1, 2) {
            ops.push(byte_edit(rng, &mut out, donor));
        }
        class = if class == Class::Tree {
            Class::TreeBytes
        } else {
            Class::Bytes
        };
    }
    out.truncate(max.max(valid.len() * 2 + 64));
    Mutant {
        bytes: out,
        class,
        ops,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tree_round_trips_and_the_rng_is_stable() {
        // field 1 varint 150, field 2 a message holding field 1 "hi", field 3 fixed32.
        let buf = [
            0x08, 0x96, 0x01, 0x12, 0x04, 0x0a, 0x02, b'h', b'i', 0x1d, 1, 2, 3, 4,
        ];
        let fields = parse(&buf, 4).unwrap();
        assert_eq!(encode(&fields), buf);
        let mut a = Rng::new(7);
        let mut b = Rng::new(7);
        assert_eq!(a.next_u64(), b.next_u64());
    }
}
