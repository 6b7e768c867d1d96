//! Tyre-force and road-damage metrics (MODELS.md §4 and §8).
//!
//! Inputs are force histories sampled at a uniform time step, in newtons, of
//! the road on the tyre (positive up, never negative in a run; see MODELS §1).
//! Conventions used throughout:
//!
//! - **Dynamic part** of a force: `F - F_static`, with `F_static` the static
//!   load passed in (not the sample mean; a run that starts at static
//!   equilibrium on a level road has mean ≈ static).
//! - **DLC** (dynamic load coefficient) = RMS(`F - F_static`) / `F_static`.
//! - **Fourth-power law**: with the standard axle `P_s` = 80 kN
//!   ([`STANDARD_AXLE_LOAD_N`]), one passage of an axle load history `P(t)`
//!   does `mean_t[(P/P_s)⁴]` equivalent standard axle loads (ESAL). Taking the
//!   time average is the same as averaging over the road length travelled at
//!   constant speed, so the number is the road-damage index per passage,
//!   averaged along the road. Its ratio to the static-load damage
//!   `(P_static/P_s)⁴` is the *dynamic damage ratio* `E[(F/F_static)⁴]`,
//!   which for a Gaussian dynamic load equals `1 + 6 DLC² + 3 DLC⁴`
//!   (MODELS §8).
//! - **Contact loss**: a sample is out of contact when its force is `<= 0`
//!   (or when the caller's contact flag says so).
//!
//! Empty inputs give zeros (never `NaN`); a non-positive static load gives
//! zero for every ratio to it (DLC, damage ratio, normalised levels).

use super::stats;

/// Load of one standard axle for the fourth-power law, 80 kN.
pub const STANDARD_AXLE_LOAD_N: f64 = 80_000.0;

/// Summary of one tyre (or axle) force history. See the module docs for the
/// conventions.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TyreForceStats {
    /// Number of samples.
    pub samples: usize,
    /// Length of the history, `samples * dt` (s).
    pub duration_s: f64,
    /// Static load passed in (N).
    pub static_n: f64,
    /// Mean force (N).
    pub mean_n: f64,
    /// RMS of the total force (N).
    pub rms_n: f64,
    /// RMS of the dynamic part `F - F_static` (N).
    pub rms_dynamic_n: f64,
    /// Standard deviation of the force about its own mean (N).
    pub std_dev_n: f64,
    /// Smallest force (N).
    pub min_n: f64,
    /// Largest force (N).
    pub max_n: f64,
    /// Peak-to-peak force `max - min` (N).
    pub p2p_n: f64,
    /// Dynamic load coefficient `rms_dynamic_n / static_n` (-).
    pub dlc: f64,
    /// Share of samples out of contact (0–1).
    pub contact_loss_fraction: f64,
    /// Number of separate out-of-contact events (runs of consecutive samples).
    pub contact_loss_count: usize,
    /// Total time out of contact, out-of-contact samples × dt (s).
    pub contact_loss_time_s: f64,
    /// Longest single out-of-contact event (s).
    pub longest_contact_loss_s: f64,
    /// Fourth-power road-damage index `mean[(F/P_s)⁴]`, `P_s` = 80 kN:
    /// equivalent standard axle loads per passage when `F` is an axle load
    /// (use [`axle_force`] to sum the tyres of an axle first).
    pub damage_fourth_power: f64,
    /// Static-load damage `(F_static/P_s)⁴` (ESAL per passage of the same
    /// load without dynamics).
    pub damage_static: f64,
    /// Dynamic damage ratio `damage_fourth_power / damage_static =
    /// mean[(F/F_static)⁴]` (-); 1 for a constant load.
    pub damage_ratio: f64,
}

/// Statistics of a tyre force history `force_n` (N) sampled every `dt_s`
/// seconds, with static load `static_n` (N).
///
/// `in_contact`, when given, overrides the force test for contact loss:
/// sample `i` is out of contact when `in_contact[i]` is `false`. Samples past
/// the end of a shorter flag slice fall back to the force test (`F <= 0`).
/// Each run of consecutive out-of-contact samples is one event; its duration
/// is its number of samples × `dt_s` (a sampled-data estimate, at most one
/// step off per event edge).
pub fn tyre_force_stats(
    force_n: &[f64],
    static_n: f64,
    dt_s: f64,
    in_contact: Option<&[bool]>,
) -> TyreForceStats {
    let mut acc = TyreForceAccumulator::new(static_n, dt_s);
    for (i, &f) in force_n.iter().enumerate() {
        let lost = match in_contact {
            Some(flags) if i < flags.len() => !flags[i],
            _ => f <= 0.0,
        };
        acc.push(f, lost);
    }
    acc.finish()
}

/// [`tyre_force_stats`] sample by sample (the solver's reductions use it
/// without storing the history): [`Self::push`] each sample, then
/// [`Self::finish`].
#[derive(Debug, Clone)]
pub struct TyreForceAccumulator {
    static_n: f64,
    dt_s: f64,
    per_static: f64,
    n: usize,
    sum: f64,
    sum_sq: f64,
    sum_dyn_sq: f64,
    sum_esal: f64,
    sum_ratio: f64,
    min_n: f64,
    max_n: f64,
    lost_samples: usize,
    events: usize,
    run: usize,
    longest: usize,
}

impl TyreForceAccumulator {
    pub fn new(static_n: f64, dt_s: f64) -> Self {
        TyreForceAccumulator {
            static_n,
            dt_s: if dt_s.is_finite() && dt_s > 0.0 {
                dt_s
            } else {
                0.0
            },
            per_static: if positive(static_n) {
                1.0 / static_n
            } else {
                0.0
            },
            n: 0,
            sum: 0.0,
            sum_sq: 0.0,
            sum_dyn_sq: 0.0,
            sum_esal: 0.0,
            sum_ratio: 0.0,
            min_n: f64::INFINITY,
            max_n: f64::NEG_INFINITY,
            lost_samples: 0,
            events: 0,
            run: 0,
            longest: 0,
        }
    }

    /// One sample: force `f` (N), `lost` when the tyre is out of contact.
    #[inline]
    pub fn push(&mut self, f: f64, lost: bool) {
        let s = self.static_n;
        self.n += 1;
        self.sum += f;
        self.sum_sq += f * f;
        self.sum_dyn_sq += (f - s) * (f - s);
        self.sum_esal += fourth(f / STANDARD_AXLE_LOAD_N);
        self.sum_ratio += fourth(f * self.per_static);
        self.min_n = self.min_n.min(f);
        self.max_n = self.max_n.max(f);
        self.count_contact(lost);
    }

    /// A sample's contact: losses, their events and the longest run.
    #[inline(always)]
    fn count_contact(&mut self, lost: bool) {
        if lost {
            self.lost_samples += 1;
            if self.run == 0 {
                self.events += 1;
            }
            self.run += 1;
            self.longest = self.longest.max(self.run);
        } else {
            self.run = 0;
        }
    }

    pub fn finish(&self) -> TyreForceStats {
        let (n, static_n, dt_s) = (self.n, self.static_n, self.dt_s);
        let damage_static = fourth(static_n / STANDARD_AXLE_LOAD_N);
        if n == 0 {
            return TyreForceStats {
                static_n,
                damage_static,
                ..TyreForceStats::default()
            };
        }
        let nf = n as f64;
        let rms_dynamic_n = (self.sum_dyn_sq / nf).sqrt();
        let mean_n = self.sum / nf;
        // Variance about the mean from the sum about the static load (close
        // to the mean, so without the cancellation of Σf² − n·mean²).
        let offset = mean_n - static_n;
        let std_dev_n = (self.sum_dyn_sq / nf - offset * offset).max(0.0).sqrt();
        TyreForceStats {
            samples: n,
            duration_s: nf * dt_s,
            static_n,
            mean_n,
            rms_n: (self.sum_sq / nf).sqrt(),
            rms_dynamic_n,
            std_dev_n,
            min_n: self.min_n,
            max_n: self.max_n,
            p2p_n: self.max_n - self.min_n,
            dlc: ratio(rms_dynamic_n, static_n),
            contact_loss_fraction: self.lost_samples as f64 / nf,
            contact_loss_count: self.events,
            contact_loss_time_s: self.lost_samples as f64 * dt_s,
            longest_contact_loss_s: self.longest as f64 * dt_s,
            damage_fourth_power: self.sum_esal / nf,
            damage_static,
            damage_ratio: if positive(static_n) {
                self.sum_ratio / nf
            } else {
                0.0
            },
        }
    }
}

/// Equivalent standard axle loads per passage of an axle load history,
/// `mean[(P/P_s)⁴]` with `P_s` = 80 kN; `0.0` for an empty slice.
pub fn esal(axle_load_n: &[f64]) -> f64 {
    if axle_load_n.is_empty() {
        return 0.0;
    }
    axle_load_n
        .iter()
        .map(|p| fourth(p / STANDARD_AXLE_LOAD_N))
        .sum::<f64>()
        / axle_load_n.len() as f64
}

/// Dynamic damage ratio `mean[(F/F_static)⁴]`; `0.0` for an empty slice or a
/// non-positive static load.
pub fn fourth_power_damage_ratio(force_n: &[f64], static_n: f64) -> f64 {
    if force_n.is_empty() || !positive(static_n) {
        return 0.0;
    }
    force_n.iter().map(|f| fourth(f / static_n)).sum::<f64>() / force_n.len() as f64
}

/// Closed form of the dynamic damage ratio for a Gaussian dynamic load,
/// `E[(F/F0)⁴] = 1 + 6 DLC² + 3 DLC⁴` (MODELS §8).
pub fn gaussian_damage_ratio(dlc: f64) -> f64 {
    let d2 = dlc * dlc;
    1.0 + 6.0 * d2 + 3.0 * d2 * d2
}

/// Axle load history: the sample-by-sample sum of the tyre force histories of
/// one axle (N). The result has the length of the shortest history (empty if
/// `histories` is empty).
pub fn axle_force(histories: &[&[f64]]) -> Vec<f64> {
    let Some(n) = histories.iter().map(|h| h.len()).min() else {
        return Vec::new();
    };
    (0..n)
        .map(|i| histories.iter().map(|h| h[i]).sum())
        .collect()
}

/// Sun's peak-load criterion at one load level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeakExceedance {
    /// Level as a multiple of the static load, `k` in `F > k F_static` (-).
    pub level_ratio: f64,
    /// The level `k F_static` (N).
    pub level_n: f64,
    /// Share of the local maxima of the sampled force above the level (0–1).
    pub empirical: f64,
    /// Rayleigh-peak prediction from the DLC (0–1), see [`rayleigh_peak_exceedance`].
    pub rayleigh: f64,
    /// Gaussian prediction for the share of *time* above the level,
    /// `P(F > k F0) = ½ erfc((k-1) / (√2 DLC))` (0–1), for comparison.
    pub gaussian_time_fraction: f64,
}

/// Rayleigh prediction of the probability that a peak of the wheel load
/// exceeds `level_ratio × F_static`.
///
/// For a narrow-band Gaussian dynamic load of standard deviation
/// `σ = DLC F0` about the static load `F0`, the peaks `F0 + A` have a
/// Rayleigh-distributed amplitude `A`, so
/// `P(peak > F0 (1 + r)) = exp(-r² / (2 DLC²))`, `r = level_ratio - 1`.
/// Levels at or below the static load (`r <= 0`) give 1 (every narrow-band
/// peak is above the mean); `DLC = 0` gives 0 above static.
///
/// The criterion — the probability that the peak wheel load exceeds a given
/// share of the static load, used as a road-friendliness measure of a
/// suspension — is from L. Sun, "Optimum design of road-friendly vehicle
/// suspension systems subjected to rough pavement surfaces", *Applied
/// Mathematical Modelling* 26 (2002), cited by [J] (MODELS §4). The Rayleigh
/// peak law is the standard narrow-band result (Rice).
pub fn rayleigh_peak_exceedance(dlc: f64, level_ratio: f64) -> f64 {
    let r = level_ratio - 1.0;
    if r <= 0.0 {
        return 1.0;
    }
    if !positive(dlc) {
        return 0.0;
    }
    (-r * r / (2.0 * dlc * dlc)).exp()
}

/// Gaussian probability that the load exceeds `level_ratio × F_static` at a
/// random instant: `½ erfc((k - 1) / (√2 DLC))`. With `DLC = 0` it is 1 below
/// the static load, ½ at it and 0 above.
pub fn gaussian_load_exceedance(dlc: f64, level_ratio: f64) -> f64 {
    let r = level_ratio - 1.0;
    if !positive(dlc) {
        return if r < 0.0 {
            1.0
        } else if r == 0.0 {
            0.5
        } else {
            0.0
        };
    }
    0.5 * statrs::function::erf::erfc(r / (std::f64::consts::SQRT_2 * dlc))
}

/// Empirical peak exceedance: the share of the local maxima of `force_n`
/// (see [`stats::local_maxima`]) that are above `level_ratio × static_n`.
/// `0.0` when the history has no local maxima.
pub fn empirical_peak_exceedance(force_n: &[f64], static_n: f64, level_ratio: f64) -> f64 {
    let peaks = stats::local_maxima(force_n);
    if peaks.is_empty() {
        return 0.0;
    }
    let level = level_ratio * static_n;
    let above = peaks.iter().filter(|&&i| force_n[i] > level).count();
    above as f64 / peaks.len() as f64
}

/// Sun's criterion at several levels (multiples of the static load, e.g.
/// `[1.2, 1.5, 2.0]`): empirical peak exceedance from the local maxima of the
/// sampled force next to the Rayleigh prediction from its DLC (and the
/// Gaussian time fraction). The Rayleigh prediction assumes a narrow-band
/// Gaussian dynamic load; a broad-band load has more, smaller maxima, and its
/// empirical share lies below the prediction.
pub fn sun_peak_exceedance(
    force_n: &[f64],
    static_n: f64,
    level_ratios: &[f64],
) -> Vec<PeakExceedance> {
    let mut peaks = PeakCounter::new(static_n, level_ratios);
    for &f in force_n {
        peaks.push(f);
    }
    peaks.finish(ratio(stats::rms_about(force_n, static_n), static_n))
}

/// Four [`TyreForceAccumulator`]s side by side in the lanes of 256-bit
/// registers (AVX): each lane does the accumulator's arithmetic in the
/// same order (its minimum and maximum as the selects `f < min`, `f > max`,
/// which is `min` and `max` for every force the tyres make, none of them a
/// negative zero), so the results are the same bit for bit.
#[derive(Debug, Clone)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub struct TyreForceLanes {
    /// The four accumulators' settings and contact-loss counts (their sums
    /// are the lanes' until [`Self::finish`]).
    tyres: [TyreForceAccumulator; 4],
    n: usize,
    /// The accumulators' settings again, in the lanes' layout.
    static_n: [f64; 4],
    per_static: [f64; 4],
    sum: [f64; 4],
    sum_sq: [f64; 4],
    sum_dyn_sq: [f64; 4],
    sum_esal: [f64; 4],
    sum_ratio: [f64; 4],
    min_n: [f64; 4],
    max_n: [f64; 4],
    /// Whether a tyre's contact-loss run is open.
    in_a_run: bool,
}

impl TyreForceLanes {
    /// The four accumulators in lanes; `None` where the processor has no
    /// AVX.
    pub fn of(tyres: [TyreForceAccumulator; 4]) -> Option<Self> {
        if !crate::model::eval::has_avx() {
            return None;
        }
        Some(TyreForceLanes {
            n: 0,
            static_n: tyres.each_ref().map(|t| t.static_n),
            per_static: tyres.each_ref().map(|t| t.per_static),
            sum: [0.0; 4],
            sum_sq: [0.0; 4],
            sum_dyn_sq: [0.0; 4],
            sum_esal: [0.0; 4],
            sum_ratio: [0.0; 4],
            min_n: [f64::INFINITY; 4],
            max_n: [f64::NEG_INFINITY; 4],
            in_a_run: false,
            tyres,
        })
    }

    /// One sample of the four tyres' forces (N), as
    /// [`TyreForceAccumulator::push`] with `lost` where the force is not
    /// positive.
    #[inline]
    pub fn push(&mut self, f: &[f64; 4]) {
        // SAFETY: `of` made lanes only where the processor has AVX.
        #[cfg(target_arch = "x86_64")]
        unsafe {
            self.push_avx(f)
        }
        #[cfg(not(target_arch = "x86_64"))]
        unreachable!("lanes are made only where the processor has AVX: {f:?}")
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn push_avx(&mut self, f: &[f64; 4]) {
        use std::arch::x86_64::*;
        self.n += 1;
        // SAFETY: the loads and stores are of [f64; 4] values.
        let in_contact = unsafe {
            let load = |x: &[f64; 4]| _mm256_loadu_pd(x.as_ptr());
            let add = |acc: &mut [f64; 4], x: __m256d| {
                _mm256_storeu_pd(acc.as_mut_ptr(), _mm256_add_pd(load(acc), x))
            };
            let fourth = |x: __m256d| {
                let x2 = _mm256_mul_pd(x, x);
                _mm256_mul_pd(x2, x2)
            };
            let x = load(f);
            add(&mut self.sum, x);
            add(&mut self.sum_sq, _mm256_mul_pd(x, x));
            let d = _mm256_sub_pd(x, load(&self.static_n));
            add(&mut self.sum_dyn_sq, _mm256_mul_pd(d, d));
            let esal = _mm256_div_pd(x, _mm256_set1_pd(STANDARD_AXLE_LOAD_N));
            add(&mut self.sum_esal, fourth(esal));
            add(
                &mut self.sum_ratio,
                fourth(_mm256_mul_pd(x, load(&self.per_static))),
            );
            _mm256_storeu_pd(self.min_n.as_mut_ptr(), _mm256_min_pd(x, load(&self.min_n)));
            _mm256_storeu_pd(self.max_n.as_mut_ptr(), _mm256_max_pd(x, load(&self.max_n)));
            _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(x, _mm256_setzero_pd()))
        };
        if in_contact == 0b1111 && !self.in_a_run {
            return;
        }
        // A tyre in the air, or one that has just landed.
        for (l, t) in self.tyres.iter_mut().enumerate() {
            t.count_contact(in_contact & (1 << l) == 0);
        }
        self.in_a_run = self.tyres.iter().any(|t| t.run > 0);
    }

    /// The four accumulators, with the lanes' sums.
    pub fn finish(self) -> [TyreForceAccumulator; 4] {
        let mut tyres = self.tyres;
        for (l, t) in tyres.iter_mut().enumerate() {
            t.n = self.n;
            t.sum = self.sum[l];
            t.sum_sq = self.sum_sq[l];
            t.sum_dyn_sq = self.sum_dyn_sq[l];
            t.sum_esal = self.sum_esal[l];
            t.sum_ratio = self.sum_ratio[l];
            t.min_n = self.min_n[l];
            t.max_n = self.max_n[l];
        }
        tyres
    }
}

/// The local maxima of a force history above each of several levels,
/// counted sample by sample (for [`sun_peak_exceedance`] and the solver's
/// reductions).
#[derive(Debug, Clone)]
pub struct PeakCounter {
    maxima: stats::LocalMaxima,
    level_ratios: Vec<f64>,
    levels_n: Vec<f64>,
    peaks: usize,
    above: Vec<usize>,
}

impl PeakCounter {
    /// Levels at `level_ratios × static_n`.
    pub fn new(static_n: f64, level_ratios: &[f64]) -> Self {
        PeakCounter {
            maxima: stats::LocalMaxima::default(),
            level_ratios: level_ratios.to_vec(),
            levels_n: level_ratios.iter().map(|k| k * static_n).collect(),
            peaks: 0,
            above: vec![0; level_ratios.len()],
        }
    }

    #[inline]
    pub fn push(&mut self, f: f64) {
        if let Some(peak) = self.maxima.push(f) {
            self.peaks += 1;
            for (count, level) in self.above.iter_mut().zip(&self.levels_n) {
                *count += usize::from(peak > *level);
            }
        }
    }

    /// The exceedances, with the Rayleigh and Gaussian predictions for a
    /// force of dynamic load coefficient `dlc`.
    pub fn finish(&self, dlc: f64) -> Vec<PeakExceedance> {
        self.level_ratios
            .iter()
            .zip(&self.levels_n)
            .zip(&self.above)
            .map(|((&k, &level_n), &above)| PeakExceedance {
                level_ratio: k,
                level_n,
                empirical: if self.peaks == 0 {
                    0.0
                } else {
                    above as f64 / self.peaks as f64
                },
                rayleigh: rayleigh_peak_exceedance(dlc, k),
                gaussian_time_fraction: gaussian_load_exceedance(dlc, k),
            })
            .collect()
    }
}

/// Cebon's aggregate-force criterion on a common road grid.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AggregateForce {
    /// Road positions of the grid (m), in the frame of `distance_m`.
    pub positions_m: Vec<f64>,
    /// Aggregate force at each grid point: `Σ_axles P_j(x)^n` (N^n), with
    /// `n` = 4 for [`aggregate_force`].
    pub weighted_sum: Vec<f64>,
    /// Exponent `n` used.
    pub exponent: f64,
    /// Static aggregate force `Σ_axles P_j,static^n` (N^n); the static load of
    /// an axle is the mean of its history unless given
    /// (see [`aggregate_force_n`]).
    pub static_value: f64,
    /// Largest aggregate force (N^n).
    pub max: f64,
    /// Mean aggregate force over the grid (N^n).
    pub mean: f64,
    /// 95th percentile of the aggregate force over the grid (N^n).
    pub percentile_95: f64,
    /// `max / static_value` (-).
    pub max_ratio: f64,
    /// `mean / static_value` (-).
    pub mean_ratio: f64,
    /// `percentile_95 / static_value` (-): Cebon's 95th-percentile aggregate
    /// force, normalised by its static value.
    pub percentile_95_ratio: f64,
}

/// Cebon's aggregate fourth-power force ("weighted stress criterion") of a
/// group of axles: at each point of the road, the sum over all axles of the
/// fourth power of the force each applies there, normalised by the static
/// value computed from the mean of each history. See [`aggregate_force_n`]
/// for the conventions and for explicit static loads.
///
/// Source: D. Cebon, *Handbook of Vehicle–Road Interaction*, Swets &
/// Zeitlinger, 1999 (aggregate force criterion; the 95th-percentile aggregate
/// force, normalised by its static value, as a measure of road damage).
pub fn aggregate_force(axles: &[(f64, &[f64])], distance_m: &[f64], dx_m: f64) -> AggregateForce {
    aggregate_force_n(axles, distance_m, dx_m, 4.0, None)
}

/// Aggregate force with exponent `n`: `A(x) = Σ_j P_j(x)^n`.
///
/// - `axles`: `(lag_m, force_n)` per axle, `lag_m` the distance of that axle
///   *behind* the first axle (the first axle has lag 0), `force_n` its load
///   history at the same samples as `distance_m`.
/// - `distance_m`: road position of the first axle at each sample,
///   non-decreasing (a vehicle driving forward).
/// - `dx_m`: spacing of the common road grid.
///
/// Axle `j` is at road position `distance_m[i] - lag_j` at sample `i`; its
/// force at a grid point `x` is interpolated linearly in distance. The grid
/// covers only the stretch every axle has crossed, from
/// `distance_m[0] - min lag` to `distance_m[last] - max lag`, starting at its
/// left end. Histories are cut to the common length with `distance_m`.
/// - `static_n`: static load per axle for the normalisation, in the order
///   of `axles`; `None` (or a slice of another length) takes the mean of
///   each history, which is the static load for a run on a level road.
///
/// Empty result (zeros) when there are no axles, no overlap or `dx_m <= 0`.
pub fn aggregate_force_n(
    axles: &[(f64, &[f64])],
    distance_m: &[f64],
    dx_m: f64,
    exponent: f64,
    static_n: Option<&[f64]>,
) -> AggregateForce {
    aggregate(axles, distance_m, dx_m, exponent, static_n, Series::Keep)
}

/// Whether an aggregate force keeps its grid's series (`positions_m`,
/// `weighted_sum`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Series {
    Keep,
    Drop,
}

fn aggregate(
    axles: &[(f64, &[f64])],
    distance_m: &[f64],
    dx_m: f64,
    exponent: f64,
    static_n: Option<&[f64]>,
    series: Series,
) -> AggregateForce {
    let n = axles
        .iter()
        .map(|(_, f)| f.len())
        .min()
        .unwrap_or(0)
        .min(distance_m.len());
    let lags: Vec<f64> = axles.iter().map(|a| a.0).collect();
    let mut stream = AggregateStream::new(&lags, dx_m, exponent, n);
    let mut loads = vec![0.0; axles.len()];
    for (i, &d) in distance_m[..n].iter().enumerate() {
        for (p, (_, f)) in loads.iter_mut().zip(axles) {
            *p = f[i];
        }
        stream.push(d, &loads);
    }
    stream.finish(static_n, series)
}

/// Cebon's aggregate force formed as a run goes: the points of the common
/// road grid that the last axle has passed are summed every 4 096
/// samples, so a long run keeps the axles' loads over
/// the axle spread and one block, not their whole histories.
/// [`aggregate_force_n`] feeds one of these with stored histories.
///
/// Axle `j` is at road position `d − lag_j` when the first axle is at `d`;
/// its load at a grid point `x` is interpolated linearly in distance
/// between the samples around `x + lag_j`. The grid covers the stretch
/// every axle has crossed, `start + k dx` from `start = d₀ − min lag` to
/// `d_last − max lag`.
#[derive(Debug, Clone)]
pub struct AggregateStream {
    lags_m: Vec<f64>,
    lag_min: f64,
    lag_max: f64,
    dx_m: f64,
    exponent: f64,
    /// The first sample's position and loads (the grid starts at its
    /// position less the smallest lag; an axle's load before its first
    /// sample is this one's).
    first_m: f64,
    first_n: Vec<f64>,
    /// The samples still needed, from sample `base` on: positions, and
    /// each axle's loads (since the last summing, and the axle spread
    /// before).
    distance_m: Vec<f64>,
    loads_n: Vec<Vec<f64>>,
    base: usize,
    /// Per axle, the first sample past its last query point (absolute).
    cursor: Vec<usize>,
    /// Per axle, Σ load over all samples (its mean is the static load).
    sum_n: Vec<f64>,
    samples: usize,
    last_m: f64,
    /// `Σ_j pow(P_j)` at the grid points summed so far.
    weighted_sum: Vec<f64>,
}

/// Samples an [`AggregateStream`] takes between summing its grid points
/// (axle by axle, in one loop each).
const AGGREGATE_BLOCK: usize = 4096;

impl AggregateStream {
    /// Axles `lags_m` behind the first (the first's lag is 0), a grid
    /// spacing `dx_m` and the exponent (4 for Cebon's criterion);
    /// `points` the grid points expected (room reserved for them).
    pub fn new(lags_m: &[f64], dx_m: f64, exponent: f64, points: usize) -> Self {
        AggregateStream {
            lags_m: lags_m.to_vec(),
            lag_min: lags_m.iter().copied().fold(f64::INFINITY, f64::min),
            lag_max: lags_m.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            dx_m,
            exponent,
            first_m: f64::NAN,
            first_n: Vec::new(),
            distance_m: Vec::new(),
            loads_n: vec![Vec::new(); lags_m.len()],
            base: 0,
            cursor: vec![0; lags_m.len()],
            // Σ as `Iterator::sum` forms it (from −0).
            sum_n: vec![-0.0; lags_m.len()],
            samples: 0,
            last_m: f64::NAN,
            weighted_sum: Vec::with_capacity(points),
        }
    }

    /// Whether a grid can be laid: axles, and a positive, finite spacing.
    fn has_grid(&self) -> bool {
        !self.lags_m.is_empty() && positive(self.dx_m) && self.dx_m.is_finite()
    }

    /// One sample: the first axle at `distance_m` (never less than the
    /// last sample's), the axles' loads `loads_n` (in the order of the lags).
    #[inline]
    pub fn push(&mut self, distance_m: f64, loads_n: &[f64]) {
        debug_assert_eq!(loads_n.len(), self.lags_m.len());
        if self.samples == 0 {
            self.first_m = distance_m;
            self.first_n = loads_n.to_vec();
        }
        self.distance_m.push(distance_m);
        for ((q, s), &p) in self.loads_n.iter_mut().zip(&mut self.sum_n).zip(loads_n) {
            q.push(p);
            *s += p;
        }
        self.samples += 1;
        self.last_m = distance_m;
        if self.samples.is_multiple_of(AGGREGATE_BLOCK) {
            self.sum_passed();
        }
    }

    /// Sums the grid points every axle has passed (each axle's query point
    /// has a sample beyond it), then lets go of the samples no axle reads
    /// again.
    #[cold]
    fn sum_passed(&mut self) {
        if !self.has_grid() {
            return;
        }
        let start = self.first_m - self.lag_min;
        let mut end = self.weighted_sum.len();
        // (A last position that is not finite lays no grid.)
        while self.last_m.is_finite()
            && self.last_m > (start + end as f64 * self.dx_m) + self.lag_max
        {
            end += 1;
        }
        self.sum_points(end, f64::INFINITY);
        // Each axle reads from the sample before its cursor on.
        let keep = self.cursor.iter().min().map_or(0, |&c| c.saturating_sub(1));
        if keep > self.base {
            let drop = keep - self.base;
            self.distance_m.drain(..drop);
            for q in &mut self.loads_n {
                q.drain(..drop);
            }
            self.base = keep;
        }
    }

    /// Sums the grid points up to `end`: `Σ_j pow(P_j(x + lag_j))`, the
    /// axles' terms added in their order, each axle's load interpolated
    /// linearly in distance (a query before the first sample takes its
    /// load, one at or past `last_m` the last sample's).
    fn sum_points(&mut self, end: usize, last_m: f64) {
        let from = self.weighted_sum.len();
        if end <= from {
            return;
        }
        self.weighted_sum.resize(end, 0.0);
        let start = self.first_m - self.lag_min;
        let (dx, exponent) = (self.dx_m, self.exponent);
        let d = &self.distance_m[..];
        let w = &mut self.weighted_sum[from..end];
        for (j, f) in self.loads_n.iter().enumerate() {
            let (lag, first_n, last_n) = (self.lags_m[j], self.first_n[j], f[f.len() - 1]);
            // The grid's query points ascend: the cursor walks forward to
            // the first sample beyond each.
            let mut i = self.cursor[j] - self.base;
            for (k, w) in (from..end).zip(w.iter_mut()) {
                let xq = (start + k as f64 * dx) + lag;
                let p = if xq <= self.first_m {
                    first_n
                } else if xq >= last_m {
                    last_n
                } else {
                    while d[i] <= xq {
                        i += 1;
                    }
                    let (x0, x1, y0, y1) = (d[i - 1], d[i], f[i - 1], f[i]);
                    if x1 == x0 {
                        y1
                    } else {
                        y0 + (y1 - y0) * (xq - x0) / (x1 - x0)
                    }
                };
                *w += power_of(p, exponent);
            }
            self.cursor[j] = i + self.base;
        }
    }

    /// The aggregate force of the samples pushed: the grid's last points
    /// (which the last axle reaches only at the end), then the figures.
    /// `static_n`: the axles' static loads for the normalisation, in the
    /// order of the lags; `None` (or another length) takes each axle's
    /// mean load.
    pub fn finish(mut self, static_n: Option<&[f64]>, series: Series) -> AggregateForce {
        let empty = AggregateForce {
            exponent: self.exponent,
            ..AggregateForce::default()
        };
        if self.samples == 0 || !self.has_grid() {
            return empty;
        }
        let start = self.first_m - self.lag_min;
        let end = self.last_m - self.lag_max;
        // Also rejects NaN positions.
        if end.partial_cmp(&start).is_none_or(|o| o.is_lt()) {
            return empty;
        }
        // Tolerate rounding at the far end of the grid.
        let points = ((end - start) / self.dx_m + 1e-9).floor() as usize + 1;
        self.sum_passed();
        self.weighted_sum.truncate(points);
        self.sum_points(points, self.last_m);
        let static_value = match static_n {
            Some(s) if s.len() == self.lags_m.len() => {
                s.iter().map(|&p| power_of(p, self.exponent)).sum()
            }
            _ => self
                .sum_n
                .iter()
                .map(|&s| power_of(s / self.samples as f64, self.exponent))
                .sum(),
        };
        let mut weighted_sum = self.weighted_sum;
        let max = stats::max(&weighted_sum);
        let mean = stats::mean(&weighted_sum);
        let (positions_m, weighted_sum, percentile_95) = match series {
            Series::Keep => {
                let p95 = stats::percentile(&weighted_sum, 95.0);
                let positions = (0..points).map(|k| start + k as f64 * self.dx_m).collect();
                (positions, weighted_sum, p95)
            }
            Series::Drop => {
                let p95 = stats::percentile_in_place(&mut weighted_sum, 95.0);
                (Vec::new(), Vec::new(), p95)
            }
        };
        AggregateForce {
            max_ratio: ratio(max, static_value),
            mean_ratio: ratio(mean, static_value),
            percentile_95_ratio: ratio(percentile_95, static_value),
            positions_m,
            weighted_sum,
            exponent: self.exponent,
            static_value,
            max,
            mean,
            percentile_95,
        }
    }
}

/// `|p|^exponent` (the fourth power by two squarings).
#[inline]
fn power_of(p: f64, exponent: f64) -> f64 {
    if exponent == 4.0 {
        fourth(p)
    } else {
        p.abs().powf(exponent)
    }
}

pub(crate) fn fourth(x: f64) -> f64 {
    let x2 = x * x;
    x2 * x2
}

/// `a / b`, or 0 when `b` is not positive.
fn ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 { a / b } else { 0.0 }
}

/// `x > 0`, false for NaN (so `!positive(x)` also rejects NaN).
fn positive(x: f64) -> bool {
    x > 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A long run's stream keeps the samples over the axle spread only
    /// (the pointwise values are checked in `tests/analysis_metrics.rs`).
    #[test]
    fn aggregate_stream_keeps_only_the_axle_spread() {
        let (dx, lags) = (0.02, [0.0, 5.1, 3.7]);
        let mut stream = AggregateStream::new(&lags, dx, 4.0, 0);
        let n = 100_000;
        let load =
            |j: usize, i: usize| 40_000.0 + 5_000.0 * ((j + 1) as f64 * 1e-3 * i as f64).sin();
        let mut most = 0;
        for i in 0..n {
            stream.push(i as f64 * dx, &[load(0, i), load(1, i), load(2, i)]);
            most = most.max(stream.distance_m.len());
        }
        // 5.1 m of 0.02 m samples, and a block's.
        assert!(most <= (5.1 / dx) as usize + AGGREGATE_BLOCK + 4, "{most}");
        let last_m = (n - 1) as f64 * dx;
        let stored = stream.finish(None, Series::Keep);
        // The grid ends where the last axle's samples end.
        assert!((stored.positions_m.last().unwrap() - (last_m - 5.1)).abs() < dx);
        assert_eq!(stored.positions_m.len(), stored.weighted_sum.len());
    }

    #[test]
    fn constant_load_has_no_dynamics() {
        let f = vec![40_000.0; 100];
        let s = tyre_force_stats(&f, 40_000.0, 0.01, None);
        assert_eq!(s.dlc, 0.0);
        assert_eq!(s.p2p_n, 0.0);
        assert_eq!(s.contact_loss_count, 0);
        assert!((s.damage_ratio - 1.0).abs() < 1e-15);
        assert!((s.damage_fourth_power - 0.5_f64.powi(4)).abs() < 1e-15);
        assert!((s.duration_s - 1.0).abs() < 1e-12);
    }

    #[test]
    fn empty_and_degenerate_inputs_are_finite() {
        let s = tyre_force_stats(&[], 40_000.0, 0.01, None);
        assert_eq!(s.samples, 0);
        assert_eq!(s.dlc, 0.0);
        let s = tyre_force_stats(&[1.0, 2.0], 0.0, 0.0, None);
        assert_eq!(s.dlc, 0.0);
        assert_eq!(s.damage_ratio, 0.0);
        assert!(axle_force(&[]).is_empty());
        let a = aggregate_force(&[], &[], 0.1);
        assert!(a.positions_m.is_empty());
        assert_eq!(a.percentile_95_ratio, 0.0);
        assert!(sun_peak_exceedance(&[], 1.0, &[1.2])[0].empirical == 0.0);
    }

    #[test]
    fn one_pass_statistics_match_two_pass_ones() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let static_n = 40_000.0;
        // A mean off the static load, some samples in the air.
        let f: Vec<f64> = (0..5000)
            .map(|_| (static_n * 1.02 + rng.random_range(-42_000.0..42_000.0_f64)).max(0.0))
            .collect();
        let s = tyre_force_stats(&f, static_n, 0.001, None);
        let mean = stats::mean(&f);
        assert!((s.mean_n - mean).abs() <= 1e-12 * mean);
        let two_pass = stats::rms_about(&f, mean);
        assert!(
            (s.std_dev_n - two_pass).abs() <= 1e-10 * two_pass,
            "{} {two_pass}",
            s.std_dev_n
        );
        assert_eq!(s.rms_dynamic_n, stats::rms_about(&f, static_n));
        assert_eq!(s.min_n, stats::min(&f));
        assert_eq!(s.max_n, stats::max(&f));
        let lost = f.iter().filter(|&&x| x <= 0.0).count();
        assert!(lost > 0 && s.contact_loss_count > 0);
        assert_eq!(s.contact_loss_fraction, lost as f64 / f.len() as f64);
        let e = sun_peak_exceedance(&f, static_n, &[1.2]);
        assert_eq!(e[0].empirical, empirical_peak_exceedance(&f, static_n, 1.2));
    }

    #[test]
    fn axle_sum_uses_shortest() {
        let a = [1.0, 2.0, 3.0];
        let b = [10.0, 20.0];
        assert_eq!(axle_force(&[&a, &b]), vec![11.0, 22.0]);
    }

    #[test]
    fn rayleigh_limits() {
        assert_eq!(rayleigh_peak_exceedance(0.1, 1.0), 1.0);
        assert!((rayleigh_peak_exceedance(0.1, 1.2) - (-2.0_f64).exp()).abs() < 1e-15);
        assert_eq!(rayleigh_peak_exceedance(0.0, 1.2), 0.0);
        assert!((gaussian_load_exceedance(0.1, 1.0) - 0.5).abs() < 1e-15);
    }

    /// Four tyres in lanes give the four accumulators' statistics, bit for
    /// bit: random loads with stretches in the air (one tyre lifting twice,
    /// two at once, one landing on the last sample), through
    /// `MetricsReducer`'s test of contact (a force that is not positive).
    #[test]
    fn tyre_force_lanes_give_the_accumulators_results() {
        let statics = [31_000.0, 29_500.0, 41_000.0, 44_000.0];
        let make = || statics.map(|s| TyreForceAccumulator::new(s, 1e-3));
        let Some(mut lanes) = TyreForceLanes::of(make()) else {
            eprintln!("this processor has no AVX: the lanes are not used");
            return;
        };
        let mut one = make();
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let mut uniform = move || rng.random_range(0.0..1.0);
        let samples = 5000;
        for k in 0..samples {
            let air = [
                // Lifting again with every tyre down in between.
                (300..340).contains(&k) || (600..610).contains(&k),
                (1200..1300).contains(&k),
                (1250..1400).contains(&k),
                k >= samples - 7,
            ];
            let f: [f64; 4] = std::array::from_fn(|l| {
                if air[l] {
                    0.0
                } else {
                    statics[l] * (0.2 + 1.6 * uniform())
                }
            });
            lanes.push(&f);
            for (t, &f) in one.iter_mut().zip(&f) {
                let in_contact = f > 0.0;
                t.push(f, !in_contact);
            }
        }
        for (l, (a, b)) in lanes.finish().iter().zip(&one).enumerate() {
            let (a, b) = (a.finish(), b.finish());
            assert!(a.contact_loss_count > 0, "tyre {l} lifts");
            assert_eq!(format!("{a:?}"), format!("{b:?}"), "tyre {l}");
        }
    }
}
