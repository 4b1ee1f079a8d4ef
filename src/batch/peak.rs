//! The FMA peak of this CPU, measured: independent chains of fused multiply–adds on the widest
//! vectors the CPU has, on one thread or on several at once, in f64 (the CPU kernel's precision)
//! or f32 (the GPU kernel's, for the fallback adapter that runs on these cores).
//!
//! The nominal peak ([`crate::commands::cpu_peak`]: frequency × lanes × 2 FMA ports × 2) assumes
//! that every FMA port is as wide as the widest instruction set and that the core runs at the
//! frequency /proc/cpuinfo states. Neither need hold: AMD's Zen 4 runs a 512-bit FMA on its two
//! 256-bit pipes, half the nominal rate, and a core may run above or below its nominal clock.
//! The measured peak is what the core does with nothing but FMAs, in the same run as the
//! benchmark it is compared with.

use std::time::Instant;

/// Independent accumulators: enough to cover an FMA latency of 4–5 cycles on two ports, few
/// enough to stay in 16 vector registers.
const CHAINS: usize = 12;

/// FMAs per chain per call of the timed loop.
const STEPS: u64 = 1 << 14;

/// FLOP/s (an FMA counted as 2) that `threads` threads reach together, each running 12
/// independent FMA chains for `seconds`, in f32 (`f32`) or f64.
pub fn fma_peak(threads: usize, f32: bool, seconds: f64) -> f64 {
    let threads = threads.max(1);
    std::thread::scope(|s| {
        let runs: Vec<_> = (0..threads).map(|_| s.spawn(move || one_thread(f32, seconds))).collect();
        runs.into_iter().map(|r| r.join().unwrap_or(0.0)).sum()
    })
}

/// [`fma_peak`] on every thread of a rayon pool at once (`None`: the global pool): the peak of
/// the very threads that run a batch on it, which stay awake for the batch that follows.
pub(crate) fn fma_peak_on(pool: Option<&rayon::ThreadPool>, f32: bool, seconds: f64) -> f64 {
    let runs = match pool {
        Some(p) => p.broadcast(|_| one_thread(f32, seconds)),
        None => rayon::broadcast(|_| one_thread(f32, seconds)),
    };
    runs.into_iter().sum()
}

/// FLOP/s of one thread.
fn one_thread(f32: bool, seconds: f64) -> f64 {
    let t = Instant::now();
    let (mut flops, mut sink) = (0u64, 0.0);
    while flops == 0 || t.elapsed().as_secs_f64() < seconds {
        let (x, lanes) = chains(STEPS, f32);
        sink += x;
        flops += STEPS * (CHAINS * lanes) as u64 * 2;
    }
    std::hint::black_box(sink);
    flops as f64 / t.elapsed().as_secs_f64()
}

/// `steps` FMAs x ← x·½ + ½ on each of [`CHAINS`] vectors of the widest kind: the sum of the
/// accumulators (each lane tends to 1 from its start, without overflow or denormals) and the
/// lanes per vector.
fn chains(steps: u64, f32: bool) -> (f64, usize) {
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has the features the functions are compiled for.
            return unsafe { if f32 { (x86::avx512_ps(steps), 16) } else { (x86::avx512_pd(steps), 8) } };
        }
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            // SAFETY: as above.
            return unsafe { if f32 { (x86::avx2_ps(steps), 8) } else { (x86::avx2_pd(steps), 4) } };
        }
    }
    if f32 { (portable_ps(steps), 4) } else { (portable_pd(steps), 2) }
}

/// The chains on arrays, for CPUs without AVX2: what the compiler makes of them.
macro_rules! portable {
    ($name:ident, $elem:ty, $lanes:expr) => {
        fn $name(steps: u64) -> f64 {
            let mut acc = [[0.0 as $elem; $lanes]; CHAINS];
            for (i, v) in acc.iter_mut().enumerate() {
                *v = [i as $elem; $lanes];
            }
            let mut acc = std::hint::black_box(acc);
            for _ in 0..steps {
                for v in &mut acc {
                    for x in v.iter_mut() {
                        *x = x.mul_add(0.5, 0.5);
                    }
                }
            }
            acc.iter().flatten().map(|&x| x as f64).sum()
        }
    };
}
portable!(portable_pd, f64, 2);
portable!(portable_ps, f32, 4);

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::CHAINS;
    use std::arch::x86_64::*;

    macro_rules! chains {
        ($name:ident, $feature:literal, $t:ty, $set1:ident, $fmadd:ident, $store:ident, $lanes:expr, $elem:ty) => {
            #[target_feature(enable = $feature)]
            pub(super) fn $name(steps: u64) -> f64 {
                let half = $set1(0.5);
                let mut acc: [$t; CHAINS] = [$set1(0.0); CHAINS];
                for (i, v) in acc.iter_mut().enumerate() {
                    *v = $set1(i as $elem);
                }
                let mut acc = std::hint::black_box(acc);
                for _ in 0..steps {
                    for v in &mut acc {
                        *v = $fmadd(*v, half, half);
                    }
                }
                let mut sum = 0.0;
                for v in acc {
                    let mut lanes = [0.0 as $elem; $lanes];
                    // SAFETY: `lanes` holds one vector.
                    unsafe { $store(lanes.as_mut_ptr(), v) };
                    sum += lanes.iter().map(|&x| x as f64).sum::<f64>();
                }
                sum
            }
        };
    }
    chains!(avx512_pd, "avx512f", __m512d, _mm512_set1_pd, _mm512_fmadd_pd, _mm512_storeu_pd, 8, f64);
    chains!(avx512_ps, "avx512f", __m512, _mm512_set1_ps, _mm512_fmadd_ps, _mm512_storeu_ps, 16, f32);
    chains!(avx2_pd, "avx2,fma", __m256d, _mm256_set1_pd, _mm256_fmadd_pd, _mm256_storeu_pd, 4, f64);
    chains!(avx2_ps, "avx2,fma", __m256, _mm256_set1_ps, _mm256_fmadd_ps, _mm256_storeu_ps, 8, f32);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The chains compute what they claim: after enough steps every lane is 1 (x ← x/2 + 1/2
    /// from its start), in both precisions; the measured rates are positive and below 64 FLOP a
    /// cycle at 10 GHz.
    #[test]
    fn chains_reach_their_fixed_point() {
        for f32 in [false, true] {
            let (sum, lanes) = chains(200, f32);
            assert_eq!(sum, (CHAINS * lanes) as f64, "f32 {f32}");
            let r = fma_peak(1, f32, 0.01);
            assert!(r > 1e8 && r < 64.0 * 10e9, "{r}");
        }
    }
}
