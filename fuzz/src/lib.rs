//! Shared parts of the fuzz targets: the pipeline target's input format ([`input`]) and
//! the seeded chunking the framer targets use ([`chunks`]).

pub mod input;

/// Splits `data` into chunks of 1 to 2 × `typical` bytes, the sizes drawn from a generator
/// seeded with `seed`: the same bytes arrive in a different chunking for each seed.
pub fn chunks(data: &[u8], seed: u8, typical: usize) -> Vec<&[u8]> {
    let mut state = u32::from(seed).wrapping_mul(0x9E37_79B9) | 1;
    let mut rest = data;
    let mut out = Vec::new();
    while !rest.is_empty() {
        // xorshift32
        state ^= state << 13;
        state ^= state >> 17;
        state ^= state << 5;
        let len = (1 + state as usize % (2 * typical)).min(rest.len());
        let (chunk, tail) = rest.split_at(len);
        out.push(chunk);
        rest = tail;
    }
    out
}
