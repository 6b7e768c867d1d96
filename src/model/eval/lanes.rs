//! Four kernels side by side in the lanes of 256-bit registers (AVX): the
//! corners of a run (a rigid body's suspension corners) and the tyres on
//! the rigid road, four at a time. Each lane does its scalar kernel's
//! arithmetic in the same order, and the forces are scattered to the DOFs
//! one lane after the other as the scalar kernels do it, so the results
//! are the same bit for bit; only the instructions are fewer (a full car's
//! corners and tyres: about half of them).
//!
//! The lanes are used where the processor has AVX (checked once, when an
//! [`Evaluator`](super::Evaluator) is made); elsewhere the scalar kernels
//! run.

// Elsewhere the lanes are made but never run.
#![cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]

use super::{Corner, TwoRate, TyreKernel};

/// Whether this processor runs the lanes.
pub(super) fn available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Four indices into a list, and whether they are consecutive (then the
/// four values are read and written as one vector: the usual case, as a
/// model lists its wheels, tyres and corners in the same order).
#[derive(Debug, Clone, Copy)]
pub(super) struct Four {
    at: [usize; 4],
    consecutive: bool,
}

impl Four {
    fn of(at: [usize; 4]) -> Self {
        Four {
            at,
            consecutive: (0..4).all(|l| at[l] == at[0] + l),
        }
    }
}

/// Four corners of four terms whose first three are on the same DOFs
/// (`CornerRun::shared`), lane by lane.
#[derive(Debug, Clone)]
pub(super) struct CornerLanes {
    /// Coefficient of each term, `c[term][lane]`.
    c: [[f64; 4]; 4],
    /// The fourth term's DOF (the wheel).
    wheel: Four,
    /// Spring rate, N/m; extension and compression damping, N s/m.
    k: [f64; 4],
    extension: [f64; 4],
    compression: [f64; 4],
    /// Model indices of the springs and the dampers.
    spring: Four,
    damper: Four,
}

impl CornerLanes {
    pub(super) fn of(corners: &[Corner<4, TwoRate>; 4]) -> Self {
        CornerLanes {
            c: std::array::from_fn(|term| std::array::from_fn(|l| corners[l].at.c[term])),
            wheel: Four::of(corners.map(|c| c.at.dof[3])),
            k: corners.map(|c| c.k),
            extension: corners.map(|c| c.damping.extension),
            compression: corners.map(|c| c.damping.compression),
            spring: Four::of(corners.map(|c| c.spring)),
            damper: Four::of(corners.map(|c| c.damper)),
        }
    }
}

/// Four tyres of one term each (wheels on the rigid road), lane by lane.
#[derive(Debug, Clone)]
pub(super) struct TyreLanes {
    dof: Four,
    /// The coordinate's coefficient (1: the wheel's height).
    c: [f64; 4],
    /// Stiffness N/m and damping N s/m.
    k: [f64; 4],
    damping: [f64; 4],
    /// Model indices.
    tyre: Four,
}

impl TyreLanes {
    /// Whether the four tyres' inputs and outputs are read and written as
    /// blocks (for the tests).
    #[cfg(test)]
    pub(super) fn tyre_reads_a_block(&self) -> bool {
        self.tyre.consecutive
    }

    pub(super) fn of(tyres: &[TyreKernel<1>; 4]) -> Self {
        TyreLanes {
            dof: Four::of(tyres.map(|t| t.at.dof[0])),
            c: tyres.map(|t| t.at.c[0]),
            k: tyres.map(|t| t.k),
            damping: tyres.map(|t| t.c),
            tyre: Four::of(tyres.map(|t| t.tyre)),
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::super::{CornerRun, ElementOutputs, Elements, Probe};
    use super::*;
    use std::arch::x86_64::*;

    /// The four values of a register.
    #[inline(always)]
    unsafe fn lanes(x: __m256d) -> [f64; 4] {
        let mut a = [0.0; 4];
        unsafe { _mm256_storeu_pd(a.as_mut_ptr(), x) };
        a
    }

    /// `x[at[l]]` in lane l.
    ///
    /// # Safety
    /// Every index is below `x.len()`.
    #[inline(always)]
    unsafe fn gather(x: &[f64], f: &Four) -> __m256d {
        unsafe {
            let at = &f.at;
            if f.consecutive {
                return _mm256_loadu_pd(x.as_ptr().add(at[0]));
            }
            _mm256_setr_pd(
                *x.get_unchecked(at[0]),
                *x.get_unchecked(at[1]),
                *x.get_unchecked(at[2]),
                *x.get_unchecked(at[3]),
            )
        }
    }

    /// `x[at[l]] = v[l]`, lane after lane.
    ///
    /// # Safety
    /// Every index is below `x.len()`.
    #[inline(always)]
    unsafe fn scatter(x: &mut [f64], f: &Four, v: __m256d) {
        unsafe {
            if f.consecutive {
                return _mm256_storeu_pd(x.as_mut_ptr().add(f.at[0]), v);
            }
            for (&at, v) in f.at.iter().zip(lanes(v)) {
                *x.get_unchecked_mut(at) = v;
            }
        }
    }

    /// `x[at[l]] += v[l]`, lane after lane (an index may repeat).
    ///
    /// # Safety
    /// Every index is below `x.len()`.
    #[inline(always)]
    unsafe fn add_to(x: &mut [f64], f: &Four, v: __m256d) {
        unsafe {
            if f.consecutive {
                let p = x.as_mut_ptr().add(f.at[0]);
                return _mm256_storeu_pd(p, _mm256_add_pd(_mm256_loadu_pd(p), v));
            }
            for (&at, v) in f.at.iter().zip(lanes(v)) {
                *x.get_unchecked_mut(at) += v;
            }
        }
    }

    /// Lane masks by the four bits of a pattern (bit l: lane l).
    const MASKS: [[i64; 4]; 16] = {
        let mut m = [[0; 4]; 16];
        let mut bits = 0;
        while bits < 16 {
            let mut l = 0;
            while l < 4 {
                m[bits][l] = if bits & (1 << l) != 0 { -1 } else { 0 };
                l += 1;
            }
            bits += 1;
        }
        m
    };

    #[inline(always)]
    unsafe fn load(x: &[f64; 4]) -> __m256d {
        unsafe { _mm256_loadu_pd(x.as_ptr()) }
    }

    /// [`CornerRun::add_forces`](super::super::CornerRun) for the corners
    /// in `groups` (then `tail` one by one), with the shared DOFs `shared`.
    ///
    /// # Safety
    /// As `Corner::add_force`; the lanes' DOFs and model indices are the
    /// corners'.
    #[target_feature(enable = "avx")]
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub(in super::super) unsafe fn corner_run<const PROBE: bool>(
        shared: [usize; 3],
        groups: &[CornerLanes],
        tail: &[Corner<4, TwoRate>],
        q: &[f64],
        v: &[f64],
        forces: &mut [f64],
        el: &mut Elements,
        out: &mut ElementOutputs,
        p: &mut Probe,
    ) {
        unsafe {
            let (values, mut sums) = CornerRun::read_shared(shared, q, v, forces);
            let ([q0, q1, q2], [v0, v1, v2]) = values;
            let zero = _mm256_setzero_pd();
            let (q0v, q1v, q2v) = (_mm256_set1_pd(q0), _mm256_set1_pd(q1), _mm256_set1_pd(q2));
            let (v0v, v1v, v2v) = (_mm256_set1_pd(v0), _mm256_set1_pd(v1), _mm256_set1_pd(v2));
            for g in groups {
                let [c0, c1, c2, c3] = [load(&g.c[0]), load(&g.c[1]), load(&g.c[2]), load(&g.c[3])];
                let (qw, vw) = (gather(q, &g.wheel), gather(v, &g.wheel));
                // `Chunk::apply`'s sums, term by term from 0.
                let r = _mm256_add_pd(zero, _mm256_mul_pd(c0, q0v));
                let r = _mm256_add_pd(r, _mm256_mul_pd(c1, q1v));
                let r = _mm256_add_pd(r, _mm256_mul_pd(c2, q2v));
                let r = _mm256_add_pd(r, _mm256_mul_pd(c3, qw));
                let rd = _mm256_add_pd(zero, _mm256_mul_pd(c0, v0v));
                let rd = _mm256_add_pd(rd, _mm256_mul_pd(c1, v1v));
                let rd = _mm256_add_pd(rd, _mm256_mul_pd(c2, v2v));
                let rd = _mm256_add_pd(rd, _mm256_mul_pd(c3, vw));
                // `Corner::force`.
                let t = _mm256_mul_pd(load(&g.k), r);
                let extending = _mm256_cmp_pd::<_CMP_GE_OQ>(rd, zero);
                let rate = _mm256_blendv_pd(load(&g.compression), load(&g.extension), extending);
                let td = _mm256_mul_pd(rate, rd);
                let power = _mm256_mul_pd(td, rd);
                scatter(out.damper_power, &g.damper, power);
                if PROBE {
                    scatter(&mut p.spring_force_n, &g.spring, t);
                    scatter(&mut p.spring_extension_m, &g.spring, r);
                    scatter(&mut p.damper_force_n, &g.damper, td);
                    scatter(&mut p.damper_velocity_mps, &g.damper, rd);
                    scatter(&mut p.damper_power_w, &g.damper, power);
                }
                let f = _mm256_sub_pd(_mm256_sub_pd(zero, t), td);
                // Scattered corner after corner.
                let (a0, a1) = (lanes(_mm256_mul_pd(c0, f)), lanes(_mm256_mul_pd(c1, f)));
                let a2 = lanes(_mm256_mul_pd(c2, f));
                for l in 0..4 {
                    sums[0] += a0[l];
                    sums[1] += a1[l];
                    sums[2] += a2[l];
                }
                // The wheels are not among the shared DOFs (a coordinate
                // has each DOF once).
                add_to(forces, &g.wheel, _mm256_mul_pd(c3, f));
            }
            for c in tail {
                c.add_in_run::<PROBE>(values, &mut sums, q, v, forces, el, out, p);
            }
            CornerRun::write_shared(shared, sums, forces);
        }
    }

    /// `tyre_force` and the scatter of `TyreKernel::add_force` for four
    /// tyres on the rigid road.
    ///
    /// # Safety
    /// As `tyre_force`; the lanes' DOFs and model indices are the tyres'.
    #[target_feature(enable = "avx")]
    #[inline]
    pub(in super::super) unsafe fn tyres<const PROBE: bool>(
        g: &TyreLanes,
        q: &[f64],
        v: &[f64],
        forces: &mut [f64],
        out: &mut ElementOutputs,
        p: &mut Probe,
    ) {
        unsafe {
            let zero = _mm256_setzero_pd();
            let c = load(&g.c);
            let r = _mm256_add_pd(zero, _mm256_mul_pd(c, gather(q, &g.dof)));
            let rd = _mm256_add_pd(zero, _mm256_mul_pd(c, gather(v, &g.dof)));
            let (height, rate) = if g.tyre.consecutive {
                // (height, rate) of four tyres in a row.
                let at = out.inputs.as_ptr().add(g.tyre.at[0]) as *const f64;
                let (a, b) = (_mm256_loadu_pd(at), _mm256_loadu_pd(at.add(4)));
                let (lo, hi) = (
                    _mm256_permute2f128_pd::<0x20>(a, b),
                    _mm256_permute2f128_pd::<0x31>(a, b),
                );
                (_mm256_unpacklo_pd(lo, hi), _mm256_unpackhi_pd(lo, hi))
            } else {
                let input = |l: usize| *out.inputs.get_unchecked(g.tyre.at[l]);
                let (i0, i1, i2, i3) = (input(0), input(1), input(2), input(3));
                (
                    _mm256_setr_pd(i0.height_m, i1.height_m, i2.height_m, i3.height_m),
                    _mm256_setr_pd(i0.rate_mps, i1.rate_mps, i2.rate_mps, i3.rate_mps),
                )
            };
            let d = _mm256_sub_pd(height, r);
            let dd = _mm256_sub_pd(rate, rd);
            let k = load(&g.k);
            let gf = _mm256_add_pd(_mm256_mul_pd(k, d), _mm256_mul_pd(load(&g.damping), dd));
            scatter(out.switching, &g.tyre, gf);
            let on = |l: usize| usize::from(*out.contact.get_unchecked(g.tyre.at[l])) << l;
            let bits = on(0) | on(1) | on(2) | on(3);
            let contact = _mm256_loadu_pd(MASKS[bits].as_ptr() as *const f64);
            let f = _mm256_blendv_pd(zero, gf, contact);
            // `d.max(0.0)`: 0 where d is not above 0 (or NaN).
            let held = _mm256_mul_pd(k, _mm256_max_pd(d, zero));
            let diss = _mm256_mul_pd(_mm256_sub_pd(f, held), dd);
            scatter(out.tyre_dissipation, &g.tyre, diss);
            scatter(out.road_work, &g.tyre, _mm256_mul_pd(f, rate));
            if PROBE {
                scatter(&mut p.tyre_force_n, &g.tyre, f);
                scatter(&mut p.tyre_compression_m, &g.tyre, d);
                scatter(&mut p.tyre_power_w, &g.tyre, diss);
            }
            add_to(forces, &g.dof, _mm256_mul_pd(c, f));
        }
    }
}

#[cfg(target_arch = "x86_64")]
pub(super) use avx::{corner_run, tyres};
