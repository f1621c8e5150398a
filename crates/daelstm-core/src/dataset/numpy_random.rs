//! numpy's legacy `RandomState`, as far as the standard test windows need it: MT19937 seeded from
//! one integer, and `randint(low, high)` with numpy's masked rejection sampling. Reproducing it bit
//! for bit is what makes our test windows the ones every published Human3.6M number was measured on.

const N: usize = 624;
const M: usize = 397;

/// `numpy.random.RandomState(seed)` for an integer seed.
pub struct RandomState {
    state: [u32; N],
    pos: usize,
}

impl RandomState {
    /// Seeds like `RandomState(seed)` (Matsumoto and Nishimura's `init_genrand`).
    pub fn new(seed: u32) -> Self {
        let mut state = [0u32; N];
        state[0] = seed;
        for i in 1..N {
            let prev = state[i - 1];
            state[i] = 1_812_433_253u32
                .wrapping_mul(prev ^ (prev >> 30))
                .wrapping_add(i as u32);
        }
        RandomState { state, pos: N }
    }

    fn refill(&mut self) {
        const UPPER: u32 = 0x8000_0000;
        const LOWER: u32 = 0x7fff_ffff;
        for i in 0..N {
            let y = (self.state[i] & UPPER) | (self.state[(i + 1) % N] & LOWER);
            let mag = if y & 1 == 1 { 0x9908_b0df } else { 0 };
            self.state[i] = self.state[(i + M) % N] ^ (y >> 1) ^ mag;
        }
        self.pos = 0;
    }

    /// The next 32-bit output (`genrand_int32`).
    pub fn next_u32(&mut self) -> u32 {
        if self.pos >= N {
            self.refill();
        }
        let mut y = self.state[self.pos];
        self.pos += 1;
        y ^= y >> 11;
        y ^= (y << 7) & 0x9d2c_5680;
        y ^= (y << 15) & 0xefc6_0000;
        y ^ (y >> 18)
    }

    /// `random_sample()`: uniform in `[0, 1)` with 53 random bits, numpy's recipe.
    pub fn random_sample(&mut self) -> f64 {
        let a = (self.next_u32() >> 5) as f64;
        let b = (self.next_u32() >> 6) as f64;
        (a * 67_108_864.0 + b) / 9_007_199_254_740_992.0
    }

    /// `randint(low, high)`: uniform in `[low, high)`. Like numpy's legacy path, draws 32-bit words,
    /// masks them to the smallest all-ones mask covering the range, and rejects values past it.
    ///
    /// # Panics
    /// If `high <= low` (numpy raises `ValueError`), or the range exceeds 32 bits.
    pub fn randint(&mut self, low: i64, high: i64) -> i64 {
        assert!(high > low, "randint: high ({high}) must exceed low ({low})");
        let range = (high - 1 - low) as u64;
        assert!(
            range <= u32::MAX as u64,
            "randint: ranges over 32 bits are not needed here"
        );
        if range == 0 {
            return low;
        }
        let mask = u64::MAX >> range.leading_zeros();
        loop {
            let v = self.next_u32() as u64 & mask;
            if v <= range {
                return low + v as i64;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_reference_mt19937() {
        // Matsumoto and Nishimura's mt19937ar: init_genrand(5489), the 1st and 10000th outputs.
        let mut rng = RandomState::new(5489);
        assert_eq!(rng.next_u32(), 3_499_211_612);
        let last = (1..10_000).map(|_| rng.next_u32()).last().unwrap();
        assert_eq!(last, 4_123_659_995);
    }

    #[test]
    fn randint_matches_numpy() {
        // python3 -c "import numpy as np; r=np.random.RandomState(1234567890);
        //             print([r.randint(16, 1350) for _ in range(4)], r.randint(0, 1), r.randint(-5, 100))"
        let mut rng = RandomState::new(1_234_567_890);
        let draws: Vec<i64> = (0..4).map(|_| rng.randint(16, 1350)).collect();
        assert_eq!(draws, NUMPY_DRAWS);
        assert_eq!(rng.randint(0, 1), 0);
        assert_eq!(rng.randint(-5, 100), NUMPY_LAST);
    }

    #[test]
    fn random_sample_matches_numpy() {
        // python3 -c "import numpy as np; print(np.random.RandomState(7).random_sample(2).tolist())"
        let mut rng = RandomState::new(7);
        assert_eq!([rng.random_sample(), rng.random_sample()], NUMPY_SAMPLES);
    }

    const NUMPY_SAMPLES: [f64; 2] = [0.07630828937395717, 0.7799187922401146];
    const NUMPY_DRAWS: [i64; 4] = [1087, 1180, 1329, 955];
    const NUMPY_LAST: i64 = 55;
}
