//! `W` configurations side by side: the scalar of the CPU batch kernel ([`super::kernel`]).
//!
//! Every operation is a loop over the `W` lanes, written so that LLVM turns it into one vector
//! instruction (or two) inside the kernel's `#[target_feature]` entry points; `W = 1` is one
//! configuration with the same code. Multiply–add is fused ([`f64::mul_add`]), so every entry
//! point (AVX-512, AVX2 + FMA, the portable one) rounds alike.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// One f64 per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(transparent)]
pub(crate) struct Lanes<const W: usize>(pub [f64; W]);

/// One flag per lane (the result of a comparison): all ones or all zeros, as a vector
/// comparison leaves it, so that tests and blends stay in vector registers.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Mask<const W: usize>([i64; W]);

impl<const W: usize> Lanes<W> {
    /// Every lane `x`.
    #[inline(always)]
    pub fn splat(x: f64) -> Self {
        Lanes([x; W])
    }

    /// Every lane zero.
    #[inline(always)]
    pub fn zero() -> Self {
        Lanes([0.0; W])
    }

    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut r = self.0;
        for x in &mut r {
            *x = f(*x);
        }
        Lanes(r)
    }

    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut r = self.0;
        for (x, y) in r.iter_mut().zip(o.0) {
            *x = f(*x, y);
        }
        Lanes(r)
    }

    #[inline(always)]
    fn test(self, o: Self, f: impl Fn(f64, f64) -> bool) -> Mask<W> {
        let mut m = [0; W];
        for i in 0..W {
            m[i] = -(f(self.0[i], o.0[i]) as i64);
        }
        Mask(m)
    }

    /// `self · a + b`, rounded once.
    #[inline(always)]
    pub fn mul_add(self, a: Self, b: Self) -> Self {
        let mut r = self.0;
        for i in 0..W {
            r[i] = r[i].mul_add(a.0[i], b.0[i]);
        }
        Lanes(r)
    }

    /// √x.
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }

    /// |x|.
    #[inline(always)]
    pub fn abs(self) -> Self {
        self.map(f64::abs)
    }

    /// The larger of the two, lane by lane (NaN-ignoring, like [`f64::max`]).
    #[inline(always)]
    pub fn max(self, o: Self) -> Self {
        self.zip(o, f64::max)
    }

    /// The smaller of the two, lane by lane.
    #[inline(always)]
    pub fn min(self, o: Self) -> Self {
        self.zip(o, f64::min)
    }

    /// The smaller of the two where neither is NaN, `o` where either is: one `minpd`, for
    /// operands known not to be NaN or where a NaN result does not matter.
    #[inline(always)]
    pub fn min_ordered(self, o: Self) -> Self {
        self.zip(o, |x, y| if x < y { x } else { y })
    }

    /// Lanes where `self < 0`.
    #[inline(always)]
    pub fn lt_zero(self) -> Mask<W> {
        self.test(Lanes::zero(), |a, b| a < b)
    }

    /// Lanes where `self ≤ o`.
    #[inline(always)]
    pub fn le(self, o: Self) -> Mask<W> {
        self.test(o, |a, b| a <= b)
    }

    /// Lanes where `self == o`.
    #[inline(always)]
    pub fn eq(self, o: Self) -> Mask<W> {
        self.test(o, |a, b| a == b)
    }

    /// Lanes where `self > o`.
    #[inline(always)]
    pub fn gt(self, o: Self) -> Mask<W> {
        self.test(o, |a, b| a > b)
    }
}

/// c₀ + z c₁ + … + zᵏ cₖ.
#[inline(always)]
fn horner<const W: usize>(z: Lanes<W>, c: &[f64]) -> Lanes<W> {
    let mut acc = Lanes::zero();
    for &k in c.iter().rev() {
        acc = acc.mul_add(z, Lanes::splat(k));
    }
    acc
}

/// π/2 in three parts (53 + 53 + 53 bits) for the argument reduction of [`Lanes::sin_cos`].
const PIO2: [f64; 3] = [std::f64::consts::FRAC_PI_2, 6.123233995736766e-17, -1.4973849048591698e-33];

impl<const W: usize> Lanes<W> {
    /// (sin x, cos x) lane by lane, vectorized: x = jπ/2 + r with |r| ≤ π/4 (Cody–Waite, the
    /// fused products exact), fdlibm's minimax kernels on r (< 1 ulp), the quadrant j mod 4
    /// choosing signs and order. Lanes beyond |x| = 1e5, where three parts of π/2 no longer
    /// suffice, go through [`f64::sin_cos`].
    #[inline(always)]
    #[allow(clippy::excessive_precision)] // fdlibm's coefficients as it prints them
    pub fn sin_cos(self) -> (Self, Self) {
        if self.abs().le(Lanes::splat(1e5)).not().any() {
            let (mut s, mut c) = (self, self);
            for l in 0..W {
                (s.0[l], c.0[l]) = self.0[l].sin_cos();
            }
            return (s, c);
        }
        let j = (self * std::f64::consts::FRAC_2_PI).map(f64::round_ties_even);
        let r = (-j).mul_add(Lanes::splat(PIO2[0]), self);
        let r = (-j).mul_add(Lanes::splat(PIO2[1]), r);
        let r = (-j).mul_add(Lanes::splat(PIO2[2]), r);
        let z = r * r;
        // __kernel_sin: r + r³ (S1 + z (S2 + … + z S6)).
        let sp = horner(
            z,
            &[
                8.33333333332248946124e-03,
                -1.98412698298579493134e-04,
                2.75573137070700676789e-06,
                -2.50507602534068634195e-08,
                1.58969099521155010221e-10,
            ],
        );
        let sin_r = (z * r).mul_add(z.mul_add(sp, Lanes::splat(-1.66666666666666324348e-01)), r);
        // __kernel_cos: w + ((1 − w − z/2) + z·z·C(z)), w = 1 − z/2.
        let cp = horner(
            z,
            &[
                4.16666666666666019037e-02,
                -1.38888888888741095749e-03,
                2.48015872894767294178e-05,
                -2.75573143513906633035e-07,
                2.08757232129817482790e-09,
                -1.13596475577881948265e-11,
            ],
        );
        let hz = z * 0.5;
        let w = Lanes::splat(1.0) - hz;
        let cos_r = w + (((Lanes::splat(1.0) - w) - hz) + z * (z * cp));
        // The quadrant's signs as exact factors ±1 (sin negated in quadrants 2 and 3, cos in 1
        // and 2) and one comparison for the swap: the same bits as negating under the masks of
        // `quadrant == 1 | 3` etc., without the masks, whose `or`s LLVM built lane by lane on
        // AVX-512 (a chain of some 30 dependent blends and tests per call, 45 % of the samples
        // of planar3's kinematics alone on the AVX-512 EPYC). This way, the same output bits,
        // planar3's full set took 0.92× the time and REDIESTRO's 0.95× there (medians of 8
        // alternating 1 s runs of `examples/batch_kernel`, one thread), planar3's kinematics
        // alone 0.74× (one run each).
        let quadrant = j - (j * 0.25).map(f64::floor) * 4.0;
        let half = (quadrant * 0.5).map(f64::floor);
        let odd = (quadrant - half * 2.0).gt(Lanes::splat(0.5));
        let (s, c) = (odd.select(cos_r, sin_r), odd.select(sin_r, cos_r));
        let sign_s = half * -2.0 + 1.0;
        let sign_c = (quadrant - 1.5).abs().map(f64::floor) * 2.0 - 1.0;
        (s * sign_s, c * sign_c)
    }
}

impl<const W: usize> Lanes<W> {
    /// ∛x lane by lane for x in [[`CBRT_MIN`], [`CBRT_MAX`]], vectorized; other lanes get a
    /// meaningless value (no trap). fdlibm's first guess within 3.3 % (the high word divided
    /// by 3, by a 32 × 32-bit product, plus its bias), then three Halley steps
    /// y ← y·(y³ + 2x)/(2y³ + x), each cubing the relative error (3e-2, 2e-5, 6e-15, then
    /// rounding: within 3 ulp of the true root over the range). The range keeps y³ + 2x finite
    /// and y³ normal.
    #[inline(always)]
    pub fn cbrt(self) -> Self {
        let mut y = self.map(|x| {
            let hx = x.to_bits() >> 32;
            f64::from_bits((((hx * 0xAAAA_AAAB) >> 33) + CBRT_BIAS) << 32)
        });
        for _ in 0..3 {
            let y3 = y * y * y;
            y = y * ((y3 + self + self) / (y3 + y3 + self));
        }
        y
    }
}

/// The range of [`Lanes::cbrt`].
pub(crate) const CBRT_MIN: f64 = 1e-250;
/// The range of [`Lanes::cbrt`].
pub(crate) const CBRT_MAX: f64 = 1e300;
/// fdlibm's B1 = (1023 − 1023/3 − 0.03306235651)·2²⁰: the biased exponent's share that the
/// division by 3 leaves out, less what centres the first guess's error over a binade.
const CBRT_BIAS: u64 = 715_094_163;

impl<const W: usize> Mask<W> {
    /// Lanes where either holds.
    #[inline(always)]
    pub fn or(self, o: Self) -> Self {
        let mut m = self.0;
        for i in 0..W {
            m[i] |= o.0[i];
        }
        Mask(m)
    }

    /// Lanes where this does not hold.
    #[inline(always)]
    pub fn not(self) -> Self {
        let mut m = self.0;
        for x in &mut m {
            *x = !*x;
        }
        Mask(m)
    }

    /// The lanes' bits: all ones where this holds, zero elsewhere.
    #[inline(always)]
    pub fn bits(self) -> [u64; W] {
        let mut b = [0; W];
        for i in 0..W {
            b[i] = self.0[i] as u64;
        }
        b
    }

    /// `self` and `o`.
    #[inline(always)]
    pub fn and(self, o: Self) -> Self {
        let mut m = self.0;
        for i in 0..W {
            m[i] &= o.0[i];
        }
        Mask(m)
    }

    /// A mask that holds in every lane, or in none.
    #[inline(always)]
    pub fn all(holds: bool) -> Self {
        Mask([-(holds as i64); W])
    }

    /// True if any lane holds.
    #[inline(always)]
    pub fn any(self) -> bool {
        self.lanes_set() != 0
    }

    /// The lanes that hold, as bits (lane i: bit i): on x86-64, one `vmovmskpd` for every 4
    /// lanes, where LLVM would pack the compare results of two registers into bytes first (a
    /// chain of shuffles on the way to every test of a rotation).
    #[inline(always)]
    pub fn lanes_set(self) -> u32 {
        const { assert!(W <= 32, "at most 32 lanes a mask") };
        #[cfg(target_arch = "x86_64")]
        if W.is_multiple_of(4) {
            let mut set = 0;
            for c in 0..W / 4 {
                let quad = [self.0[4 * c], self.0[4 * c + 1], self.0[4 * c + 2], self.0[4 * c + 3]];
                // SAFETY: groups of 4 lanes or more run only where the CPU has AVX
                // ([`crate::batch::kernel`]'s generic entry checks).
                set |= (unsafe { sign_bits(std::mem::transmute::<[i64; 4], std::arch::x86_64::__m256d>(quad)) } as u32)
                    << (4 * c);
            }
            return set;
        }
        let mut set = 0;
        for (i, x) in self.0.into_iter().enumerate() {
            set |= ((x != 0) as u32) << i;
        }
        set
    }

    /// [`Mask::lanes_set`] where every lane holds.
    pub const FULL: u32 = if W >= 32 { u32::MAX } else { (1 << W) - 1 };

    /// `a` where the mask holds, `b` elsewhere.
    #[inline(always)]
    pub fn select(self, a: Lanes<W>, b: Lanes<W>) -> Lanes<W> {
        let mut r = b.0;
        for i in 0..W {
            let bits = (a.0[i].to_bits() & self.0[i] as u64) | (r[i].to_bits() & !self.0[i] as u64);
            r[i] = f64::from_bits(bits);
        }
        Lanes(r)
    }
}

/// The sign bits of four f64 lanes (`vmovmskpd`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
fn sign_bits(x: std::arch::x86_64::__m256d) -> i32 {
    std::arch::x86_64::_mm256_movemask_pd(x)
}

macro_rules! binary {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const W: usize> $tr for Lanes<W> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                self.zip(o, |a, b| a $op b)
            }
        }
        impl<const W: usize> $tr<f64> for Lanes<W> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: f64) -> Self {
                self.map(|a| a $op o)
            }
        }
    };
}
binary!(Add, add, +);
binary!(Sub, sub, -);
binary!(Mul, mul, *);
binary!(Div, div, /);

impl<const W: usize> Neg for Lanes<W> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

/// A 3-vector of lanes.
pub(crate) type V3<const W: usize> = [Lanes<W>; 3];

/// `[e(0), e(1), e(2)]` for `by3!(|i| e(i))`, written out: closures are not always inlined,
/// and outside the kernel's `#[target_feature]` entry points a fused multiply–add is a library
/// call.
macro_rules! by3 {
    (|$i:ident| $e:expr) => {
        [
            {
                let $i = 0;
                $e
            },
            {
                let $i = 1;
                $e
            },
            {
                let $i = 2;
                $e
            },
        ]
    };
}
pub(crate) use by3;

/// a · b.
#[inline(always)]
pub(crate) fn dot<const W: usize>(a: &V3<W>, b: &V3<W>) -> Lanes<W> {
    a[2].mul_add(b[2], a[1].mul_add(b[1], a[0] * b[0]))
}

/// a × b.
#[inline(always)]
pub(crate) fn cross<const W: usize>(a: &V3<W>, b: &V3<W>) -> V3<W> {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// a + b.
#[inline(always)]
pub(crate) fn add<const W: usize>(a: &V3<W>, b: &V3<W>) -> V3<W> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// a − b.
#[inline(always)]
pub(crate) fn sub<const W: usize>(a: &V3<W>, b: &V3<W>) -> V3<W> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// a · s.
#[inline(always)]
pub(crate) fn scale<const W: usize>(a: &V3<W>, s: Lanes<W>) -> V3<W> {
    [a[0] * s, a[1] * s, a[2] * s]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_act_lane_by_lane_as_f64_does() {
        let a = [1.0, -2.0, 0.0, 4.0, 1e-300];
        let b = [3.0, 0.5, -7.0, 2.0, 1e300];
        let (la, lb) = (Lanes(a), Lanes(b));
        for i in 0..5 {
            assert_eq!((la + lb).0[i], a[i] + b[i]);
            assert_eq!((la - lb).0[i], a[i] - b[i]);
            assert_eq!((la * lb).0[i], a[i] * b[i]);
            assert_eq!((la / lb).0[i], a[i] / b[i]);
            assert_eq!(la.mul_add(lb, lb).0[i], a[i].mul_add(b[i], b[i]));
            assert_eq!(lb.abs().sqrt().0[i], b[i].abs().sqrt());
            assert_eq!(la.max(lb).0[i], a[i].max(b[i]));
            assert_eq!(la.min(lb).0[i], a[i].min(b[i]));
            assert_eq!(la.min_ordered(lb).0[i], a[i].min(b[i]));
            assert_eq!(la.le(lb).select(la, lb).0[i], if a[i] <= b[i] { a[i] } else { b[i] });
        }
        assert!(la.gt(lb).any() && !la.eq(la).not().any());
        // min_ordered: `o` where either is NaN (minpd), where min ignores the NaN.
        let (x, nan) = (Lanes([1.0, f64::NAN]), Lanes([f64::NAN, 2.0]));
        assert!(x.min_ordered(nan).0[0].is_nan() && x.min_ordered(nan).0[1] == 2.0);
        let lt = Lanes([0.0, -0.0, -1.0, 2.0, f64::NAN, -f64::INFINITY, -1e-300, 3.0]).lt_zero();
        assert_eq!(lt.bits().map(|b| b & 1), [0, 0, 1, 0, 0, 1, 1, 0], "x < 0: not -0, not NaN");
    }

    /// The vector cube root against the library's (within 1 ulp of the truth): within 4 ulp
    /// relative over its whole range, binade ends and powers of 2 and 10 included.
    #[test]
    fn cbrt_matches_the_library() {
        let mut rng = crate::util::SplitMix64::new(5);
        let mut xs: Vec<f64> = (0..200_000).map(|_| 10f64.powf(rng.range(-250.0, 300.0))).collect();
        xs.extend((-800..=900).map(|k| 2f64.powi(k)).filter(|x| (CBRT_MIN..=CBRT_MAX).contains(x)));
        xs.extend((-249..=300).map(|k| 10f64.powi(k)));
        xs.extend([CBRT_MIN, CBRT_MAX, 1.0, 8.0, 27.0, 0.125, 3.0, 1.0 - f64::EPSILON, 2.0 - 2.0 * f64::EPSILON]);
        let mut worst = 0f64;
        for chunk in xs.chunks(8) {
            let mut x = [1.0; 8];
            x[..chunk.len()].copy_from_slice(chunk);
            let got = Lanes(x).cbrt();
            for (l, &x) in x.iter().enumerate() {
                worst = worst.max((got.0[l] / x.cbrt() - 1.0).abs());
            }
        }
        assert!(worst <= 4.0 * f64::EPSILON, "worst relative difference {worst:e}");
    }

    /// A mask's lanes as bits, on the `vmovmskpd` path (4 and 8 lanes, where the CPU has AVX)
    /// and the portable one (2 and 5), against the lanes' own flags.
    #[test]
    fn lanes_set_is_the_lanes_flags() {
        fn check<const W: usize>(x: [f64; W]) {
            let m = Lanes(x).lt_zero();
            let want: u32 = (0..W).filter(|&i| x[i] < 0.0).map(|i| 1 << i).sum();
            assert_eq!(m.lanes_set(), want, "{x:?}");
            assert_eq!(m.any(), want != 0);
            assert_eq!(m.not().lanes_set(), Mask::<W>::FULL & !want);
        }
        check([-1.0, 0.0]);
        check([0.0, -0.0, -1.0, f64::NAN, -3.0]);
        #[cfg(target_arch = "x86_64")]
        if !is_x86_feature_detected!("avx") {
            return;
        }
        check([-1.0, 2.0, -0.0, -1e-300]);
        check([0.0, -0.0, -1.0, 2.0, f64::NAN, -f64::INFINITY, -1e-300, 3.0]);
        check([-1.0; 8]);
        check([1.0; 8]);
    }

    /// The vector sine and cosine against the library's, within 2 ulp relative (both are within
    /// 1 ulp of the truth), on every quadrant, at multiples of π/2 and past the reduction limit.
    #[test]
    fn sin_cos_matches_the_library() {
        let mut rng = crate::util::SplitMix64::new(3);
        let mut xs: Vec<f64> =
            (0..200_000).map(|i| rng.range(-1.0, 1.0) * [1e-8, 1.0, 7.0, 100.0, 9e4][i % 5]).collect();
        xs.extend((-20..=20).map(|k| k as f64 * std::f64::consts::FRAC_PI_2));
        xs.extend([0.0, -0.0, 1e-300, 2e5, -3e7, 1e300]);
        for chunk in xs.chunks(4) {
            let mut lanes = [chunk[0]; 4];
            lanes[..chunk.len()].copy_from_slice(chunk);
            let (s, c) = Lanes(lanes).sin_cos();
            for (l, &x) in chunk.iter().enumerate() {
                let (ws, wc) = x.sin_cos();
                assert!((s.0[l] - ws).abs() <= 2.0 * f64::EPSILON * ws.abs(), "sin {x}: {} vs {ws}", s.0[l]);
                assert!((c.0[l] - wc).abs() <= 2.0 * f64::EPSILON * wc.abs(), "cos {x}: {} vs {wc}", c.0[l]);
            }
        }
        let (s, c) = Lanes([0.0, 0.0]).sin_cos();
        assert_eq!((s.0, c.0), ([0.0, 0.0], [1.0, 1.0]), "exact at 0 (the singular configurations rely on it)");
    }
}
