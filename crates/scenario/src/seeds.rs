//! Seeding: every random draw comes from a portable generator (PCG-64 MCG, `rand_pcg`)
//! seeded by `(scenario seed, run index, purpose)` through SplitMix64, so that the force, the
//! model error and the initial perturbation are independent streams, and a Monte Carlo run's
//! draws depend only on its index (not on the number of threads or on the horizon).

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;

/// What a stream is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// The end-effector force realisation.
    Force = 1,
    /// ΔJ, ΔB of (27).
    Uncertainty = 2,
    /// The initial-state perturbation.
    Initial = 3,
    /// The random gain search of `tune`.
    Tune = 4,
    /// The flight computer's sensor noise.
    Sensors = 5,
    /// The flight computer's valve timing.
    Valves = 6,
}

/// SplitMix64's finaliser (Steele, Lea & Flood 2014).
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of stream `stream` of run `run` of a scenario seeded `seed`.
pub fn stream_seed(seed: u64, run: u64, stream: Stream) -> u64 {
    mix(mix(mix(seed) ^ run) ^ stream as u64)
}

/// A generator for stream `stream` of run `run`.
pub fn rng_for(seed: u64, run: u64, stream: Stream) -> Pcg64Mcg {
    Pcg64Mcg::seed_from_u64(stream_seed(seed, run, stream))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_and_are_stable() {
        let a = stream_seed(1, 0, Stream::Force);
        assert_ne!(a, stream_seed(1, 0, Stream::Uncertainty));
        assert_ne!(a, stream_seed(1, 1, Stream::Force));
        assert_ne!(a, stream_seed(2, 0, Stream::Force));
        // Pinned: a change here changes every published realisation.
        assert_eq!(mix(0), 0xE220_A839_7B1D_CDAF);
    }
}
