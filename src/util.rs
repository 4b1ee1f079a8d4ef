//! Deterministic random numbers and quasi-random sequences (no global state, reproducible runs).

/// SplitMix64: a small, fast, well-distributed 64-bit generator, seeded explicitly.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator with the given seed.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// The first 16 primes: the bases of the Halton sequence, one per joint.
const PRIMES: [u32; 16] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53];

/// The Halton low-discrepancy sequence in up to 16 dimensions, randomly shifted modulo 1
/// (Cranley–Patterson) so that different seeds give different, equally uniform point sets.
#[derive(Clone, Debug)]
pub struct Halton {
    shift: Vec<f64>,
}

impl Halton {
    /// A sequence in `dim` ≤ 16 dimensions with the shift drawn from `seed`.
    pub fn new(dim: usize, seed: u64) -> Self {
        assert!(dim <= PRIMES.len(), "Halton sequence supports up to {} dimensions", PRIMES.len());
        let mut rng = SplitMix64::new(seed);
        Self { shift: (0..dim).map(|_| rng.uniform()).collect() }
    }

    /// Point `index` of the sequence, in [0, 1)^dim.
    pub fn point(&self, index: u64, out: &mut [f64]) {
        for (d, (o, s)) in out.iter_mut().zip(&self.shift).enumerate() {
            let b = PRIMES[d] as u64;
            let (mut i, mut f, mut x) = (index + 1, 1.0, 0.0);
            while i > 0 {
                f /= b as f64;
                x += f * (i % b) as f64;
                i /= b;
            }
            let v = x + s;
            *o = v - v.floor();
        }
    }
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub fn progress(len: u64, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} ({per_sec}, eta {eta})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halton_is_uniform_in_every_dimension() {
        let h = Halton::new(7, 3);
        let mut p = [0.0; 7];
        let mut bins = [[0usize; 10]; 7];
        let n = 100_000;
        for i in 0..n {
            h.point(i, &mut p);
            for d in 0..7 {
                bins[d][(p[d] * 10.0) as usize] += 1;
            }
        }
        for d in 0..7 {
            for b in bins[d] {
                assert!((b as f64 - n as f64 / 10.0).abs() < 0.002 * n as f64, "dimension {d}: {:?}", bins[d]);
            }
        }
    }
}
