//! The `metrics` of a run (MODELS 4): road damage per tyre and axle, energy
//! per damper with rolling-resistance contributions, and ISO 2631-1 comfort
//! per body. Computed over the metric window.

use serde::Serialize;

use super::comfort::{Weighting, comfort_stats};
use super::damage::{
    self, TyreForceStats, aggregate_force, axle_force, sun_peak_exceedance, tyre_force_stats,
};
use crate::model::BodyRole;
use crate::solve::{RunOutput, Simulation};

/// Levels (× static load) at which Sun's peak exceedance is reported.
pub const EXCEEDANCE_LEVELS: [f64; 3] = [1.2, 1.5, 2.0];

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TyreDamage {
    pub name: String,
    pub static_n: f64,
    pub rms_dynamic_n: f64,
    pub dlc: f64,
    pub contact_losses: usize,
    pub contact_loss_time_s: f64,
    /// Mean of (F / 40 kN)^4 — a wheel is half a standard 80 kN axle.
    pub damage_ratio: f64,
    pub exceedance: Vec<Exceedance>,
    /// All statistics of the force in the window (the run summary reads them).
    #[serde(skip)]
    pub force: TyreForceStats,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Exceedance {
    pub level_ratio: f64,
    pub empirical: f64,
    pub rayleigh: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct AxleDamage {
    pub axle: String,
    pub static_n: f64,
    pub dlc: f64,
    /// Equivalent standard (80 kN) axle loads per passage, (P/80 kN)^4 averaged.
    pub esal: f64,
    /// ESAL of the static load.
    pub esal_static: f64,
    /// esal / esal_static = E[(P/P0)^4].
    pub damage_ratio: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Aggregate {
    /// 95th percentile of Σ P⁴ along the road, over its static value.
    pub p95_ratio: f64,
    pub max_ratio: f64,
    pub mean_ratio: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct DamageMetrics {
    pub tyres: Vec<TyreDamage>,
    pub axles: Vec<AxleDamage>,
    /// Cebon's aggregate fourth-power force (vehicles with several axles).
    pub aggregate_force: Option<Aggregate>,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct EnergyItem {
    pub name: String,
    /// `suspension`, `cabin`, `pavement`, `tyre`.
    pub kind: String,
    pub energy_j: f64,
    pub mean_power_w: f64,
    pub rms_power_w: f64,
    pub kwh_per_km: f64,
    /// Share of the rolling-resistance coefficient: E / (m g d).
    pub c_r: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct EnergyMetrics {
    pub items: Vec<EnergyItem>,
    pub dissipated_j: f64,
    pub kwh_per_km: f64,
    /// Σ over suspension and cabin dampers of E / (m g d).
    pub c_r_damp: f64,
    /// Σ over tyre damping of E / (m g d).
    pub c_r_tyre: f64,
    pub distance_m: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BodyComfort {
    pub name: String,
    pub rms_mps2: f64,
    /// ISO 2631-1 Wk-weighted RMS a_w, m/s².
    pub weighted_rms_mps2: f64,
    pub vdv_mps175: f64,
    pub crest_factor: f64,
    pub mtvv_mps2: f64,
    pub label: String,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Metrics {
    pub damage: DamageMetrics,
    pub energy: EnergyMetrics,
    pub comfort: Vec<BodyComfort>,
}

fn rms(v: &[f64]) -> f64 {
    super::stats::rms(v)
}

/// A seat: a point on a body (x forward, y left, in the vehicle frame, m)
/// whose vertical acceleration includes the body's pitch and roll.
#[derive(Debug, Clone, PartialEq)]
pub struct Seat {
    pub body: usize,
    pub x_m: f64,
    pub y_m: f64,
}

pub fn compute(
    sim: &Simulation,
    out: &RunOutput,
    window_s: Option<(f64, f64)>,
    seat: Option<&Seat>,
) -> Metrics {
    let t_end = out.time_s.last().copied().unwrap_or(0.0);
    let (from, to) = window_s.unwrap_or((0.0, t_end));
    let w = out.window(from, to);
    let dt = if out.len() > 1 {
        out.time_s[1] - out.time_s[0]
    } else {
        sim.settings.dt_s
    };
    let fs = 1.0 / dt;
    // The three groups read the series independently: the comfort filters
    // run beside the damage and energy sums (a run's metrics are a
    // noticeable share of a short batch run).
    let ((damage, energy), comfort) = rayon::join(
        || {
            rayon::join(
                || damage_metrics(sim, out, w.clone(), dt),
                || energy_metrics(sim, out, w.clone()),
            )
        },
        || comfort_metrics(sim, out, w.clone(), fs, seat),
    );
    Metrics {
        damage,
        energy,
        comfort,
    }
}

/// Road damage per tyre and axle over the samples `w`.
fn damage_metrics(
    sim: &Simulation,
    out: &RunOutput,
    w: std::ops::Range<usize>,
    dt: f64,
) -> DamageMetrics {
    use rayon::prelude::*;
    let model = &sim.model;
    let tyres: Vec<TyreDamage> = out
        .tyres
        .par_iter()
        .map(|t| {
            let f = &t.force_n[w.clone()];
            let s = tyre_force_stats(f, t.static_n, dt, Some(&t.in_contact[w.clone()]));
            TyreDamage {
                name: t.name.clone(),
                static_n: t.static_n,
                rms_dynamic_n: s.rms_dynamic_n,
                dlc: s.dlc,
                contact_losses: s.contact_loss_count,
                contact_loss_time_s: s.contact_loss_time_s,
                damage_ratio: s.damage_ratio,
                force: s,
                exceedance: sun_peak_exceedance(f, t.static_n, &EXCEEDANCE_LEVELS)
                    .into_iter()
                    .map(|e| Exceedance {
                        level_ratio: e.level_ratio,
                        empirical: e.empirical,
                        rayleigh: e.rayleigh,
                    })
                    .collect(),
            }
        })
        .collect();

    // Axles in order of appearance.
    let mut axle_names: Vec<String> = Vec::new();
    for t in &model.tyres {
        if !axle_names.contains(&t.axle) {
            axle_names.push(t.axle.clone());
        }
    }
    let mut axles = Vec::new();
    let mut agg_input: Vec<(f64, std::borrow::Cow<[f64]>)> = Vec::new();
    for a in &axle_names {
        let idx: Vec<usize> = (0..model.tyres.len())
            .filter(|&i| &model.tyres[i].axle == a)
            .collect();
        let hist: Vec<&[f64]> = idx
            .iter()
            .map(|&i| &out.tyres[i].force_n[w.clone()])
            .collect();
        // An axle with one tyre (a quarter car) carries that tyre's force.
        let p: std::borrow::Cow<[f64]> = match hist.as_slice() {
            [one] => (*one).into(),
            _ => axle_force(&hist).into(),
        };
        let p0: f64 = idx.iter().map(|&i| out.tyres[i].static_n).sum();
        let esal = damage::esal(&p);
        let esal_static = damage::esal(&[p0]);
        let dyn_rms = super::stats::rms_about(&p, p0);
        axles.push(AxleDamage {
            axle: a.clone(),
            static_n: p0,
            dlc: if p0 > 0.0 { dyn_rms / p0 } else { 0.0 },
            esal,
            esal_static,
            damage_ratio: if esal_static > 0.0 {
                esal / esal_static
            } else {
                0.0
            },
        });
        agg_input.push((model.tyres[idx[0]].lag_m, p));
    }
    let aggregate_force = if axle_names.len() > 1 {
        let dist = &out.distance_m[w.clone()];
        let dx = (sim.settings.speed_mps * dt).max(0.01);
        let axles_in: Vec<(f64, &[f64])> = agg_input.iter().map(|(l, p)| (*l, &p[..])).collect();
        let a = aggregate_force(&axles_in, dist, dx);
        Some(Aggregate {
            p95_ratio: a.percentile_95_ratio,
            max_ratio: a.max_ratio,
            mean_ratio: a.mean_ratio,
        })
    } else {
        None
    };
    DamageMetrics {
        tyres,
        axles,
        aggregate_force,
    }
}

/// Energy per damper and tyre over the samples `w`.
fn energy_metrics(sim: &Simulation, out: &RunOutput, w: std::ops::Range<usize>) -> EnergyMetrics {
    let model = &sim.model;
    let span = if w.is_empty() {
        0.0
    } else {
        out.time_s[w.end - 1] - out.time_s[w.start]
    };
    let distance = span * sim.settings.speed_mps;
    let weight = model.vehicle_mass_kg() * model.gravity_mps2;
    let item = |name: &str, kind: &str, energy: &[f64], power: &[f64]| {
        let e = if w.is_empty() {
            0.0
        } else {
            energy[w.end - 1] - energy[w.start]
        };
        EnergyItem {
            name: name.to_string(),
            kind: kind.to_string(),
            energy_j: e,
            mean_power_w: if span > 0.0 { e / span } else { 0.0 },
            rms_power_w: rms(&power[w.clone()]),
            kwh_per_km: if distance > 0.0 {
                e / 3.6e6 / (distance / 1e3)
            } else {
                0.0
            },
            c_r: if distance > 0.0 {
                e / (weight * distance)
            } else {
                0.0
            },
        }
    };
    let mut items: Vec<EnergyItem> = out
        .dampers
        .iter()
        .map(|d| item(&d.name, d.role, &d.energy_j, &d.power_w))
        .collect();
    items.extend(out.tyres.iter().map(|t| {
        item(
            &format!("{} damping", t.name),
            "tyre",
            &t.damping_energy_j,
            &t.damping_power_w,
        )
    }));
    let dissipated: f64 = items.iter().map(|i| i.energy_j).sum();
    EnergyMetrics {
        c_r_damp: items
            .iter()
            .filter(|i| i.kind == "suspension" || i.kind == "cabin")
            .map(|i| i.c_r)
            .sum(),
        c_r_tyre: items
            .iter()
            .filter(|i| i.kind == "tyre")
            .map(|i| i.c_r)
            .sum(),
        kwh_per_km: items.iter().map(|i| i.kwh_per_km).sum(),
        items,
        dissipated_j: dissipated,
        distance_m: distance,
    }
}

/// ISO 2631-1 comfort at each vehicle body's CG (heave), and at the seat,
/// over the samples `w` (sampled at `fs` Hz).
fn comfort_metrics(
    sim: &Simulation,
    out: &RunOutput,
    w: std::ops::Range<usize>,
    fs: f64,
    seat: Option<&Seat>,
) -> Vec<BodyComfort> {
    use rayon::prelude::*;
    let model = &sim.model;
    let acc = |i: usize| &out.dofs[i].acceleration[w.clone()];
    // (name, body, the seat's offset from the body's CG in m).
    let mut points: Vec<(String, &crate::model::Body, Option<(f64, f64)>)> = model
        .bodies
        .iter()
        .filter(|b| matches!(b.role, BodyRole::Cabin | BodyRole::Sprung))
        .map(|b| (b.name.clone(), b, None))
        .collect();
    if let Some(seat) = seat {
        let b = &model.bodies[seat.body];
        points.push((
            format!(
                "seat ({} at x = {} m, y = {} m)",
                b.name, seat.x_m, seat.y_m
            ),
            b,
            Some((seat.x_m - b.position_m[0], seat.y_m - b.position_m[1])),
        ));
    }
    points
        .into_par_iter()
        .map(|(name, b, offset)| {
            let c = match offset {
                None => comfort_stats(acc(b.heave), fs, Weighting::Wk),
                Some((x, y)) => {
                    let a = super::comfort::point_acceleration(
                        acc(b.heave),
                        b.pitch.map(acc),
                        b.roll.map(acc),
                        x,
                        y,
                    );
                    comfort_stats(&a, fs, Weighting::Wk)
                }
            };
            BodyComfort {
                name,
                rms_mps2: c.rms_mps2,
                weighted_rms_mps2: c.weighted_rms_mps2,
                vdv_mps175: c.vdv_mps175,
                crest_factor: c.crest_factor,
                mtvv_mps2: c.mtvv_mps2,
                label: c.label.to_string(),
            }
        })
        .collect()
}

impl Metrics {
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut o = String::new();
        let _ = writeln!(
            o,
            "\nroad damage        DLC     damage ratio E[(F/F0)^4]   contact losses   P(peak > 1.5 F0)"
        );
        for t in &self.damage.tyres {
            let ex = t
                .exceedance
                .iter()
                .find(|e| e.level_ratio == 1.5)
                .map(|e| e.empirical)
                .unwrap_or(0.0);
            let _ = writeln!(
                o,
                "  {:<16} {:>6.4} {:>19.4} {:>16} ({:.3} s) {:>10.4}",
                t.name, t.dlc, t.damage_ratio, t.contact_losses, t.contact_loss_time_s, ex
            );
        }
        for a in &self.damage.axles {
            let _ = writeln!(
                o,
                "  axle {:<11} static {:.1} kN, ESAL {:.4e} per passage, ratio to static {:.4}",
                a.axle,
                a.static_n / 1e3,
                a.esal,
                a.damage_ratio
            );
        }
        if let Some(a) = &self.damage.aggregate_force {
            let _ = writeln!(
                o,
                "  aggregate force (Cebon, Σ P⁴): 95th percentile {:.4} × static, max {:.4} ×",
                a.p95_ratio, a.max_ratio
            );
        }
        let _ = writeln!(
            o,
            "\nenergy             J          mean W     kWh/km       c_r"
        );
        for i in &self.energy.items {
            let _ = writeln!(
                o,
                "  {:<16} {:>10.2} {:>10.3} {:>10.3e} {:>10.3e}",
                i.name, i.energy_j, i.mean_power_w, i.kwh_per_km, i.c_r
            );
        }
        let _ = writeln!(
            o,
            "  c_r,damp = {:.3e}, c_r,tyre = {:.3e} over {:.0} m",
            self.energy.c_r_damp, self.energy.c_r_tyre, self.energy.distance_m
        );
        let _ = writeln!(
            o,
            "\ncomfort (ISO 2631-1 Wk)   a_w m/s²   VDV m/s^1.75   crest   label"
        );
        for c in &self.comfort {
            let _ = writeln!(
                o,
                "  {:<22} {:>9.4} {:>13.4} {:>7.2}   {}",
                c.name, c.weighted_rms_mps2, c.vdv_mps175, c.crest_factor, c.label
            );
        }
        o
    }
}
