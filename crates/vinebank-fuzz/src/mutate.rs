//! A small seeded byte mutator for the bounded mutation round the tests run
//! (libFuzzer brings its own, guided by coverage, for long campaigns).

/// Seeded mutations of byte strings: bit flips, interesting bytes,
/// insertions, deletions, duplications and splices. Deterministic per seed.
#[derive(Debug, Clone)]
pub struct Mutator {
    state: u64,
}

/// Bytes that decoders treat specially: varint and length edges, JSON and
/// TOML punctuation, digits, signs.
const INTERESTING: [u8; 24] = [
    0x00, 0x01, 0x7f, 0x80, 0xff, 0xfe, b'"', b'[', b']', b'{', b'}', b',', b':', b'=', b'.', b'-', b'+', b'e', b'0', b'9', b'\n', b'/',
    b'\\', b'n',
];

impl Mutator {
    /// A mutator whose choices follow from `seed`.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self { state: seed ^ 0x5DEE_CE66_D1CE_4E5B }
    }

    /// The next pseudo-random word (SplitMix64).
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A number in `0..n` (`0` when `n` is 0).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            return 0;
        }
        usize::try_from(self.next_u64() % u64::try_from(n).unwrap_or(u64::MAX)).unwrap_or(0)
    }

    /// One to four mutations of `input`; `other` is spliced from.
    pub fn mutate(&mut self, input: &[u8], other: &[u8]) -> Vec<u8> {
        let mut out = input.to_vec();
        for _ in 0..=self.below(4) {
            self.once(&mut out, other);
        }
        out
    }

    fn once(&mut self, out: &mut Vec<u8>, other: &[u8]) {
        let len = out.len();
        match self.below(9) {
            0 if len > 0 => {
                let i = self.below(len);
                out[i] ^= 1 << self.below(8);
            }
            1 if len > 0 => {
                let i = self.below(len);
                out[i] = INTERESTING[self.below(INTERESTING.len())];
            }
            2 => {
                let i = self.below(len + 1);
                let b = if self.below(2) == 0 { INTERESTING[self.below(INTERESTING.len())] } else { self.byte() };
                out.insert(i, b);
            }
            3 if len > 0 => {
                let i = self.below(len);
                let n = 1 + self.below((len - i).min(8));
                out.drain(i..i + n);
            }
            4 if len > 0 => {
                let i = self.below(len);
                let n = 1 + self.below((len - i).min(16));
                let piece: Vec<u8> = out[i..i + n].to_vec();
                let at = self.below(len + 1);
                out.splice(at..at, piece);
            }
            5 if len > 0 => out.truncate(self.below(len)),
            6 if !other.is_empty() => {
                let i = self.below(other.len());
                let n = 1 + self.below((other.len() - i).min(32));
                let at = self.below(len + 1);
                out.splice(at..at, other[i..i + n].iter().copied());
            }
            7 if len > 1 => {
                let (i, j) = (self.below(len), self.below(len));
                out.swap(i, j);
            }
            _ if len > 0 => {
                let i = self.below(len);
                out[i] = self.byte();
            }
            _ => out.push(self.byte()),
        }
    }

    fn byte(&mut self) -> u8 {
        self.next_u64().to_le_bytes()[0]
    }
}

/// FNV-1a, 64 bits: names corpus files after their content.
#[must_use]
pub fn fnv64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_gives_the_same_mutants_and_others_differ() {
        let input = b"[{\"id\": 1, \"x\": 0, \"y\": 1, \"z\": 2}]";
        let run = |seed| {
            let mut m = Mutator::new(seed);
            (0..100).map(|_| m.mutate(input, b"other")).collect::<Vec<_>>()
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
        assert!(run(7).iter().any(|m| m.as_slice() != input), "mutants differ from the input");
    }

    #[test]
    fn mutating_nothing_still_makes_input() {
        let mut m = Mutator::new(1);
        assert!((0..50).any(|_| !m.mutate(&[], &[]).is_empty()));
        assert!(m.below(0) == 0 && m.below(1) == 0);
    }
}
