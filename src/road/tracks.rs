//! Two-track roads: how the right track relates to the left one.
//!
//! - **same**: both wheels of an axle see the same profile (no roll input);
//! - **independent**: the right ISO track uses its own random stream
//!   (ChaCha stream 1 of the same seed), so the tracks are uncorrelated;
//! - **coherent**: the right track has a prescribed coherence with the left
//!   one (model below);
//! - **shift**: the right track is the left one shifted by `Δt · v` ([J]'s
//!   stand-in for a second track, Δt = 0.1 s or 1 s), implemented without a
//!   copy through [`Track::Sampled`](super::Track)'s `offset_m`.
//!
//! # Coherence model
//!
//! The coherence model is the one Project Chrono's `RandomSurfaceTerrain`
//! uses per ISO class (`RandomSurfaceTerrain::Coherence`, after Ammon's
//! isotropy-based fit as given in Mitschke & Wallentowitz, *Dynamik der
//! Kraftfahrzeuge*):
//!
//! ```text
//! γ(Ω) = [1 + (Ω · B^a / Ω_p)^w]^(-p),   Ω = 2π n  (rad/m)
//! ```
//!
//! with the track width `B` (m), `a = 1`, the road's waviness `w`, and per
//! class: A Ω_p = 8.5, p = 3.5; B 5.3, 2.2; C 3.0, 1.3; D 1.6, 0.8;
//! E 0.8, 0.5 (Ω_p in rad/m). Chrono defines no values beyond class E; we use
//! class E's for F–H (an assumption). An arbitrary `Gd(n0)` uses the values of
//! the class that contains it.
//!
//! We read γ as the coherence *function* (the correlation coefficient of the
//! two tracks per frequency, `G_LR / sqrt(G_LL G_RR)`), so the
//! magnitude-squared coherence a Welch estimate returns is `γ²`. Chrono blends
//! the two tracks' phase angles linearly with γ, which does not reproduce γ;
//! we synthesise the right spectrum exactly as
//! `R_k = γ(n_k) L_k + sqrt(1 − γ(n_k)²) N_k`, with `N_k` an independent
//! random-phase spectrum of the same PSD, so that `E[L R*] = γ E[|L|²]` and
//! both tracks keep the ISO PSD on average.

use super::Profile;
use super::iso8608::{self, IsoClass, IsoRoughness};
use super::spec::RoadError;

/// Track width for the coherence model when neither the road nor a
/// vehicle gives one (`road gen`, a vehicle without tyres on both sides), m
/// (a typical truck; assumed).
pub const DEFAULT_TRACK_WIDTH_M: f64 = 2.0;

/// How the right track is made.
#[derive(Debug, Clone, PartialEq)]
pub enum RightTrack {
    /// Same as the left, except for files that have a right column.
    Default,
    /// Identical to the left track.
    Same,
    /// Independent random stream (ISO segments only; others stay identical).
    Independent,
    /// Coherent with the left track (ISO segments only), model of the module docs.
    Coherent { track_width_m: f64 },
    /// The left track read `shift_s · v` ahead.
    Shift { shift_s: f64 },
}

impl RightTrack {
    /// Words for a road label (empty for the default/same).
    pub fn describe(&self) -> String {
        match self {
            RightTrack::Default | RightTrack::Same => String::new(),
            RightTrack::Independent => "right track independent".into(),
            RightTrack::Coherent { track_width_m } => {
                format!("right track coherent (track width {track_width_m} m)")
            }
            // The right track reads the left `shift_s · v` ahead: its wheels
            // meet each feature `shift_s` before the left ones.
            RightTrack::Shift { shift_s } if *shift_s >= 0.0 => {
                format!("right track {shift_s} s ahead of the left")
            }
            RightTrack::Shift { shift_s } => {
                format!("right track {} s behind the left", -shift_s)
            }
        }
    }
}

/// Parameters of the coherence model `γ(Ω) = [1 + (Ω B^a / Ω_p)^w]^(-p)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coherence {
    /// Ω_p, rad/m.
    pub omega_p_rad_per_m: f64,
    pub p: f64,
    pub waviness: f64,
    /// Exponent on the track width.
    pub a: f64,
    pub track_width_m: f64,
}

impl Coherence {
    /// Chrono's per-class parameters (class E's beyond E).
    pub fn for_class(class: IsoClass, track_width_m: f64, waviness: f64) -> Self {
        let (omega_p, p) = match class {
            IsoClass::A => (8.5, 3.5),
            IsoClass::B => (5.3, 2.2),
            IsoClass::C => (3.0, 1.3),
            IsoClass::D => (1.6, 0.8),
            _ => (0.8, 0.5),
        };
        Coherence {
            omega_p_rad_per_m: omega_p,
            p,
            waviness,
            a: 1.0,
            track_width_m,
        }
    }

    /// The model for a road roughness (class containing its `Gd(n0)`).
    pub fn for_roughness(r: &IsoRoughness, track_width_m: f64) -> Self {
        Coherence::for_class(IsoClass::containing(r.gd_n0_m3), track_width_m, r.waviness)
    }

    /// Coherence function γ at spatial frequency `n_cpm` (cycles/m), in [0, 1].
    pub fn gamma(&self, n_cpm: f64) -> f64 {
        let omega = std::f64::consts::TAU * n_cpm;
        (1.0 + (omega * self.track_width_m.powf(self.a) / self.omega_p_rad_per_m)
            .powf(self.waviness))
        .powf(-self.p)
    }

    /// Magnitude-squared coherence γ², what a Welch estimate measures.
    pub fn msc(&self, n_cpm: f64) -> f64 {
        self.gamma(n_cpm).powi(2)
    }
}

/// Synthesise a left ISO track and, depending on `right`, a right one
/// (`None` = identical to the left, including for `Shift`, which the caller
/// applies as an offset).
pub fn iso_pair(
    r: &IsoRoughness,
    spacing_m: f64,
    length_m: f64,
    seed: u64,
    right: &RightTrack,
) -> Result<(Profile, Option<Profile>), RoadError> {
    let g = iso8608::grid(r, spacing_m, length_m)?;
    let left_half = iso8608::spectrum(r, &g, &mut iso8608::rng(seed, 0));
    let right_half = match right {
        RightTrack::Default | RightTrack::Same | RightTrack::Shift { .. } => None,
        RightTrack::Independent => Some(iso8608::spectrum(r, &g, &mut iso8608::rng(seed, 1))),
        RightTrack::Coherent { track_width_m } => {
            if !(track_width_m.is_finite() && *track_width_m > 0.0) {
                return Err(RoadError::Invalid(format!(
                    "coherent right track: track width {track_width_m} m must be positive"
                )));
            }
            let coh = Coherence::for_roughness(r, *track_width_m);
            let indep = iso8608::spectrum(r, &g, &mut iso8608::rng(seed, 1));
            Some(
                left_half
                    .iter()
                    .zip(&indep)
                    .enumerate()
                    .map(|(i, (l, n))| {
                        let nk = (g.k_lo + i) as f64 * g.dn_cpm;
                        let gam = coh.gamma(nk);
                        l * gam + n * (1.0 - gam * gam).max(0.0).sqrt()
                    })
                    .collect(),
            )
        }
    };
    let left = Profile::new(0.0, spacing_m, iso8608::heights(&g, &left_half));
    let right = right_half.map(|h| Profile::new(0.0, spacing_m, iso8608::heights(&g, &h)));
    Ok((left, right))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coherence_model_values() {
        let c = Coherence::for_class(IsoClass::C, 2.0, 2.0);
        // Ω = 2π·0.1, (Ω·2/3)² = 0.17546 → 1.17546^-1.3
        let expect = (1.0f64 + (std::f64::consts::TAU * 0.1 * 2.0 / 3.0).powi(2)).powf(-1.3);
        assert!((c.gamma(0.1) - expect).abs() < 1e-12);
        assert!(c.gamma(1e-6) > 0.999);
        assert!(c.gamma(2.0) < 0.01);
    }

    #[test]
    fn independent_and_same() {
        let r = IsoRoughness::class(IsoClass::D);
        let (l, rn) = iso_pair(&r, 0.1, 500.0, 4, &RightTrack::Same).unwrap();
        assert!(rn.is_none());
        let (l2, ri) = iso_pair(&r, 0.1, 500.0, 4, &RightTrack::Independent).unwrap();
        assert_eq!(l, l2); // left does not depend on the right-track choice
        assert_ne!(ri.unwrap().heights_m, l.heights_m);
    }
}
