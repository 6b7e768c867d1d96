//! Small statistics helpers shared by the signal metrics.
//!
//! All functions are total: an empty slice gives `0.0` (never `NaN`), so a
//! metric computed on an empty run reads as "nothing happened". Inputs are
//! assumed finite; a `NaN` sample propagates into sums as usual.

/// Arithmetic mean; `0.0` for an empty slice.
pub fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    x.iter().sum::<f64>() / x.len() as f64
}

/// Root mean square `sqrt(mean(x²))`; `0.0` for an empty slice.
pub fn rms(x: &[f64]) -> f64 {
    rms_about(x, 0.0)
}

/// Root mean square of `x - centre`; `0.0` for an empty slice.
///
/// With `centre` = the static load this is the RMS of the dynamic part of a
/// tyre force; with `centre` = the mean it is the (population) standard
/// deviation.
pub fn rms_about(x: &[f64], centre: f64) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let sum_sq: f64 = x.iter().map(|v| (v - centre) * (v - centre)).sum();
    (sum_sq / x.len() as f64).sqrt()
}

/// Population standard deviation (divides by `n`); `0.0` for an empty slice.
pub fn std_dev(x: &[f64]) -> f64 {
    rms_about(x, mean(x))
}

/// Smallest sample; `0.0` for an empty slice.
pub fn min(x: &[f64]) -> f64 {
    x.iter().copied().reduce(f64::min).unwrap_or(0.0)
}

/// Largest sample; `0.0` for an empty slice.
pub fn max(x: &[f64]) -> f64 {
    x.iter().copied().reduce(f64::max).unwrap_or(0.0)
}

/// Largest absolute value; `0.0` for an empty slice.
pub fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// Peak-to-peak range `max - min`; `0.0` for an empty slice.
pub fn p2p(x: &[f64]) -> f64 {
    max(x) - min(x)
}

/// Percentile `p` (in percent, clamped to 0–100) with linear interpolation
/// between order statistics (the "type 7" rule of R and NumPy's default:
/// rank `h = (n-1) p/100`). `0.0` for an empty slice. Selects in a copy.
pub fn percentile(x: &[f64], p: f64) -> f64 {
    percentile_in_place(&mut x.to_vec(), p)
}

/// [`percentile`], reordering `x` instead of copying it.
pub fn percentile_in_place(x: &mut [f64], p: f64) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let (lo, frac) = rank(x.len(), p);
    // Two order statistics by selection (linear time), not a full sort;
    // in a long record, among the values at or above a threshold below
    // them (found on a sample), which are few for a high percentile.
    let (x, lo) = match tail_at_or_above_rank(x, lo) {
        Some(at) => (&mut x[..at.len], lo - at.below),
        None => (x, lo),
    };
    let (_, &mut at_lo, above) = x.select_nth_unstable_by(lo, f64::total_cmp);
    if frac == 0.0 || above.is_empty() {
        return at_lo;
    }
    let at_hi = above.iter().copied().reduce(f64::min).unwrap_or(at_lo);
    at_lo + frac * (at_hi - at_lo)
}

/// Records from this length on are narrowed before selecting.
const NARROW_FROM: usize = 1 << 16;
/// Every this many values make the sample that places the threshold.
const SAMPLE_STRIDE: usize = 64;

/// Where [`tail_at_or_above_rank`] put the tail.
struct Tail {
    /// Values below the threshold (all of rank below the one asked for).
    below: usize,
    /// The tail's length: it is `x[..len]`.
    len: usize,
}

/// Moves to the front of `x` every value not below a threshold that is
/// at most the value of rank `rank` (ascending, `f64::total_cmp`), so that
/// rank `rank` of `x` is rank `rank - below` of the front part, and the
/// values above it are in that part too. `None` (nothing moved) for short
/// records, low ranks, or when the sample's threshold is too high.
fn tail_at_or_above_rank(x: &mut [f64], rank: usize) -> Option<Tail> {
    let n = x.len();
    if n < NARROW_FROM || rank < n / 2 {
        return None;
    }
    // The sample's value a little below the rank's place: the threshold
    // lies under the rank unless the sample is far from the record.
    let mut sample: Vec<f64> = x.iter().step_by(SAMPLE_STRIDE).copied().collect();
    let margin = sample.len() / 100 + 8;
    let place = rank as f64 / n as f64 * sample.len() as f64;
    let at = (place as usize).saturating_sub(margin);
    let (_, &mut threshold, _) = sample.select_nth_unstable_by(at, f64::total_cmp);
    let mut len = 0;
    for i in 0..n {
        if x[i].total_cmp(&threshold).is_ge() {
            x.swap(i, len);
            len += 1;
        }
    }
    let below = n - len;
    (below <= rank).then_some(Tail { below, len })
}

/// [`percentile`] of data already sorted ascending.
pub fn percentile_sorted(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    if n == 0 {
        return 0.0;
    }
    let (lo, frac) = rank(n, p);
    let hi = (lo + 1).min(n - 1);
    sorted[lo] + frac * (sorted[hi] - sorted[lo])
}

/// The type-7 rank of percentile `p` (NaN: the median) among `n > 0`
/// samples: the lower order statistic's index and the fraction towards the
/// next.
fn rank(n: usize, p: f64) -> (usize, f64) {
    let p = if p.is_nan() {
        50.0
    } else {
        p.clamp(0.0, 100.0)
    };
    let h = (n - 1) as f64 * p / 100.0;
    let lo = h.floor() as usize;
    (lo, h - lo as f64)
}

/// Indices of the local maxima of `x`: samples strictly greater than the
/// previous one and not smaller than the next (`x[i-1] < x[i] >= x[i+1]`),
/// so a flat-topped peak counts once, at its first sample. The end samples
/// are never maxima (their neighbourhood is unknown).
pub fn local_maxima(x: &[f64]) -> Vec<usize> {
    let mut maxima = LocalMaxima::default();
    x.iter()
        .filter_map(|&v| maxima.push(v).map(|_| maxima.last_index))
        .collect()
}

/// [`local_maxima`] sample by sample: [`Self::push`] returns the value of
/// a local maximum when the sample after it (or after its plateau) is lower;
/// [`Self::last_index`] is then its index (its first sample's).
#[derive(Debug, Clone, Copy, Default)]
pub struct LocalMaxima {
    prev: Option<f64>,
    /// The value and index of the last rise, while it may still be a maximum.
    rise: Option<(f64, usize)>,
    /// Samples seen.
    n: usize,
    /// Index of the last maximum returned.
    pub last_index: usize,
}

impl LocalMaxima {
    #[inline]
    pub fn push(&mut self, x: f64) -> Option<f64> {
        let mut peak = None;
        match self.rise {
            // A plateau: what follows it decides.
            Some((c, _)) if x == c => {}
            Some((c, at)) if x < c => {
                peak = Some(c);
                self.last_index = at;
                self.rise = None;
            }
            Some((c, _)) => self.rise = (x > c).then_some((x, self.n)),
            None => self.rise = self.prev.filter(|&p| x > p).map(|_| (x, self.n)),
        }
        self.prev = Some(x);
        self.n += 1;
        peak
    }
}

/// Linear interpolation of `y(x)` at `xq` for `x` sorted ascending (ties
/// allowed). Values outside `[x[0], x[n-1]]` are clamped to the end values;
/// `0.0` if the slices are empty. Uses the common length of `x` and `y`.
pub fn interp_linear(x: &[f64], y: &[f64], xq: f64) -> f64 {
    let n = x.len().min(y.len());
    if n == 0 {
        return 0.0;
    }
    if xq <= x[0] {
        return y[0];
    }
    if xq >= x[n - 1] {
        return y[n - 1];
    }
    // First index with x[i] > xq; 1 <= i <= n-1 here.
    let i = x[..n].partition_point(|&v| v <= xq);
    let (x0, x1, y0, y1) = (x[i - 1], x[i], y[i - 1], y[i]);
    if x1 == x0 {
        return y1;
    }
    y0 + (y1 - y0) * (xq - x0) / (x1 - x0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_inputs_give_zero() {
        let e: [f64; 0] = [];
        for v in [
            mean(&e),
            rms(&e),
            std_dev(&e),
            min(&e),
            max(&e),
            p2p(&e),
            percentile(&e, 95.0),
        ] {
            assert_eq!(v, 0.0);
        }
        assert!(local_maxima(&e).is_empty());
        assert_eq!(interp_linear(&e, &e, 1.0), 0.0);
    }

    #[test]
    fn basic_moments() {
        let x = [1.0, -1.0, 3.0, -3.0];
        assert_eq!(mean(&x), 0.0);
        assert!((rms(&x) - 5.0_f64.sqrt()).abs() < 1e-15);
        assert_eq!(p2p(&x), 6.0);
        assert_eq!(max_abs(&x), 3.0);
        assert!((rms_about(&[2.0, 4.0], 3.0) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn percentile_type7() {
        let x: Vec<f64> = (1..=5).map(f64::from).collect();
        assert_eq!(percentile(&x, 0.0), 1.0);
        assert_eq!(percentile(&x, 100.0), 5.0);
        assert_eq!(percentile(&x, 50.0), 3.0);
        // h = 4 * 0.95 = 3.8 -> 4 + 0.8 * 1
        assert!((percentile(&x, 95.0) - 4.8).abs() < 1e-12);
    }

    /// Long records (narrowed to a tail before selecting) give the sorted
    /// record's percentiles exactly: random values, many ties, sorted both
    /// ways, constant, and a record whose sample misplaces the threshold.
    #[test]
    fn long_record_percentiles_are_the_sorted_records() {
        let n = 200_003;
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let mut random = || rng.random_range(0.0..1.0);
        let records: Vec<(&str, Vec<f64>)> = vec![
            ("random", (0..n).map(|_| random()).collect()),
            ("ties", (0..n).map(|_| (random() * 10.0).floor()).collect()),
            ("ascending", (0..n).map(|i| i as f64).collect()),
            ("descending", (0..n).map(|i| -(i as f64)).collect()),
            ("constant", vec![2.5; n]),
            (
                "sample on the peaks",
                (0..n)
                    .map(|i| {
                        if i % SAMPLE_STRIDE == 0 {
                            1e9
                        } else {
                            i as f64
                        }
                    })
                    .collect(),
            ),
        ];
        for (name, x) in &records {
            let mut sorted = x.clone();
            sorted.sort_by(f64::total_cmp);
            for p in [0.0, 10.0, 50.0, 90.0, 95.0, 99.0, 99.99, 100.0] {
                let mut v = x.clone();
                let got = percentile_in_place(&mut v, p);
                assert_eq!(got, percentile_sorted(&sorted, p), "{name}, p = {p}");
            }
        }
    }

    #[test]
    fn maxima_and_plateaus() {
        let x = [0.0, 1.0, 0.0, 2.0, 2.0, 1.0, 3.0, 3.0, 4.0, 5.0];
        assert_eq!(local_maxima(&x), vec![1, 3]);
    }

    /// The docs' definition, checked sample by sample: a rise, then a
    /// plateau of equal samples, then a fall (not at the ends).
    fn maxima_by_definition(x: &[f64]) -> Vec<usize> {
        (1..x.len().saturating_sub(1))
            .filter(|&i| {
                x[i] > x[i - 1] && {
                    let mut j = i;
                    while j + 1 < x.len() && x[j + 1] == x[i] {
                        j += 1;
                    }
                    j + 1 < x.len() && x[j + 1] < x[i]
                }
            })
            .collect()
    }

    #[test]
    fn streaming_maxima_are_the_maxima_by_definition() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        // Few distinct values: many plateaus, rises onto plateaus and
        // plateaus at the ends.
        for len in [0, 1, 2, 3, 10, 400] {
            for _ in 0..50 {
                let x: Vec<f64> = (0..len).map(|_| rng.random_range(0..4) as f64).collect();
                let found = local_maxima(&x);
                assert_eq!(found, maxima_by_definition(&x), "{x:?}");
                let mut m = LocalMaxima::default();
                let values: Vec<f64> = x.iter().filter_map(|&v| m.push(v)).collect();
                assert_eq!(values, found.iter().map(|&i| x[i]).collect::<Vec<_>>());
            }
        }
        let x = [0.0, 1.0, 0.0, 2.0, 2.0, 1.0, 3.0, 3.0, 4.0, 5.0];
        let mut m = LocalMaxima::default();
        assert_eq!(
            x.iter().filter_map(|&v| m.push(v)).collect::<Vec<_>>(),
            [1.0, 2.0]
        );
    }

    #[test]
    fn interpolation() {
        let x = [0.0, 1.0, 2.0];
        let y = [0.0, 10.0, 0.0];
        assert_eq!(interp_linear(&x, &y, 0.5), 5.0);
        assert_eq!(interp_linear(&x, &y, 1.5), 5.0);
        assert_eq!(interp_linear(&x, &y, -1.0), 0.0);
        assert_eq!(interp_linear(&x, &y, 1.0), 10.0);
    }
}
