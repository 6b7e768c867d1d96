//! The road inputs of a regular step for four tyres side by side in the
//! lanes of 256-bit registers (AVX): each lane does the scalar reading's
//! arithmetic (`Stepper::fill_step_inputs`) in the same order, so the
//! inputs are the same bit for bit. A full car's four tyres read their
//! grids in under half the instructions.

// Elsewhere the lanes are made but never run.
#![cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]

use super::AlignedTrack;

/// Four tyres in a row (model indices `first..first + 4`) that read
/// aligned grids.
pub(super) struct InputLanes<'s> {
    pub(super) first: usize,
    points: [&'s [[f64; 2]]; 4],
    /// Each grid's offset for its tyre.
    start: [usize; 4],
    /// How many whole segments (a point and the next) every lane's grid
    /// has: later steps are read one tyre at a time (they clamp).
    segments: usize,
}

impl<'s> InputLanes<'s> {
    /// The tyres `first..first + 4` reading `tracks`.
    pub(super) fn of(first: usize, tracks: [&'s AlignedTrack; 4]) -> Self {
        let points = tracks.map(|t| t.points.as_slice());
        let start = tracks.map(|t| t.start);
        let segments = (0..4)
            .map(|l| points[l].len().saturating_sub(start[l] + 1))
            .min()
            .unwrap_or(0);
        InputLanes {
            first,
            points,
            start,
            segments,
        }
    }

    /// Whether the lanes read segment `i` (all four grids have it whole).
    pub(super) fn reads(&self, i: usize) -> bool {
        i < self.segments
    }
}

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::super::Hermite;
    use super::*;
    use crate::model::eval::TyreInput;
    use std::arch::x86_64::*;

    /// Two registers of (height, rate) pairs, tyre after tyre, from the
    /// heights and the slopes of four tyres at speed `v`.
    #[inline(always)]
    unsafe fn store(at: *mut TyreInput, h: __m256d, slope: __m256d, v: __m256d) {
        unsafe {
            let rate = _mm256_mul_pd(v, slope);
            let (lo, hi) = (_mm256_unpacklo_pd(h, rate), _mm256_unpackhi_pd(h, rate));
            let at = at as *mut f64;
            _mm256_storeu_pd(at, _mm256_permute2f128_pd::<0x20>(lo, hi));
            _mm256_storeu_pd(at.add(4), _mm256_permute2f128_pd::<0x31>(lo, hi));
        }
    }

    /// `fill_step_inputs` for the four tyres of `g` at grid segment `i`:
    /// into `inputs` (`n_tyres` per point) at the step's start (point 0),
    /// its inner points and its end.
    ///
    /// # Safety
    /// The processor has AVX; `g.reads(i)`; `inputs` holds every point's
    /// tyres (`inner` and `end_point` index its points).
    #[target_feature(enable = "avx")]
    #[inline]
    pub(in super::super) unsafe fn step_inputs(
        g: &InputLanes,
        i: usize,
        v: f64,
        inner: &[(usize, Hermite)],
        end_point: usize,
        n_tyres: usize,
        inputs: &mut [TyreInput],
    ) {
        debug_assert!(g.reads(i) && g.first + 4 <= n_tyres);
        debug_assert!(inputs.len() >= (end_point + 1) * n_tyres);
        unsafe {
            // Lane l's (p0, s0, p1, s1), transposed to p0, s0, p1, s1 of
            // the four lanes.
            let at = |l: usize| g.points[l].as_ptr().add(g.start[l] + i) as *const f64;
            let (a, b, c, d) = (
                _mm256_loadu_pd(at(0)),
                _mm256_loadu_pd(at(1)),
                _mm256_loadu_pd(at(2)),
                _mm256_loadu_pd(at(3)),
            );
            let (ab_lo, ab_hi) = (_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b));
            let (cd_lo, cd_hi) = (_mm256_unpacklo_pd(c, d), _mm256_unpackhi_pd(c, d));
            let p0 = _mm256_permute2f128_pd::<0x20>(ab_lo, cd_lo);
            let s0 = _mm256_permute2f128_pd::<0x20>(ab_hi, cd_hi);
            let p1 = _mm256_permute2f128_pd::<0x31>(ab_lo, cd_lo);
            let s1 = _mm256_permute2f128_pd::<0x31>(ab_hi, cd_hi);
            let speed = _mm256_set1_pd(v);
            let base = inputs.as_mut_ptr().add(g.first);
            store(base, p0, s0, speed);
            for (p, w) in inner {
                // `Hermite::apply`, term by term.
                let weigh = |c: &[f64; 4]| {
                    let t = _mm256_mul_pd(_mm256_set1_pd(c[0]), p0);
                    let t = _mm256_add_pd(t, _mm256_mul_pd(_mm256_set1_pd(c[1]), s0));
                    let t = _mm256_add_pd(t, _mm256_mul_pd(_mm256_set1_pd(c[2]), p1));
                    _mm256_add_pd(t, _mm256_mul_pd(_mm256_set1_pd(c[3]), s1))
                };
                store(base.add(p * n_tyres), weigh(&w.h), weigh(&w.d), speed);
            }
            store(base.add(end_point * n_tyres), p1, s1, speed);
        }
    }
}

#[cfg(target_arch = "x86_64")]
pub(super) use avx::step_inputs;
