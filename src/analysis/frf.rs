//! Frequency response of the linearised model from road height to outputs.
//!
//! Conventions:
//! - Harmonic road `u_i(t) = Re(U_i e^{iωt})` under tyre i; the response is
//!   `Q = (K − ω² M + iω C)⁻¹ (input_k + iω input_c) U` (see
//!   [`crate::model::linear`]), displacements relative to static.
//! - Input ([`FrfInput`]): by default every tyre is driven by one road
//!   track, the tyre `lag_m` behind the leading axle seeing it delayed,
//!   `U_i = e^{−iω lag_i / v}` (for full cars both tracks identical). With
//!   `--from NAME` only that tyre (or the tyres of that axle) is driven,
//!   `U_i = 1`, the others see a flat road.
//! - `H(f)` is output per metre of road height; magnitude in output units
//!   per m and in dB (`20 log10 |H|`, re 1 unit/m), phase in deg in
//!   (−180°, 180°], positive = output leads the road.
//!
//! Output names ([`FrfOutput::parse`]):
//! - `tyre:NAME` — dynamic tyre force `k_t (u + z_p − z_w) + c_t (u̇ + ż_p − ż_w)`,
//!   N/m (NAME = tyre name, or an axle name: sum of its tyres);
//! - `accel:BODY` — heave acceleration of BODY, (m/s²)/m; `accel:BODY.pitch`,
//!   `accel:BODY.roll` — (rad/s²)/m; `accel:BODY.heave` as `accel:BODY`;
//! - `seat:BODY@X,Y` — vertical acceleration of the point (X, Y) m (vehicle
//!   frame; `seat:BODY@X` is on the centre line, Y = 0) on the rigid BODY, (m/s²)/m;
//! - `travel:SPRING` — change of extension of SPRING (suspension travel,
//!   positive = extension), m/m;
//! - `pavement:BODY` — displacement of a pavement body, m/m;
//! - `disp:DOF` — displacement of any DOF (`BODY` = heave), m/m or rad/m.

use std::f64::consts::TAU;

use anyhow::{Context, bail};
use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;

use crate::model::linear::LinearModel;
use crate::model::{Attach, BodyRole, DofKind, Model};

/// Which road inputs are driven.
#[derive(Debug, Clone, PartialEq)]
pub struct FrfInput {
    /// Driven tyres (indices into `model.tyres`).
    pub tyres: Vec<usize>,
    /// Apply the wheelbase delay `e^{−iω lag/v}`.
    pub delayed: bool,
    pub label: String,
}

impl FrfInput {
    /// All tyres on one track with the wheelbase delay.
    pub fn all(model: &Model) -> Self {
        FrfInput {
            tyres: (0..model.tyres.len()).collect(),
            delayed: true,
            label: "road under all tyres (one track, wheelbase delay)".into(),
        }
    }

    /// `None`/`all` = [`FrfInput::all`]; else a tyre name or an axle name.
    pub fn parse(model: &Model, name: Option<&str>) -> anyhow::Result<Self> {
        let Some(name) = name.map(str::trim).filter(|s| !s.is_empty() && *s != "all") else {
            return Ok(Self::all(model));
        };
        if let Some(i) = model.tyres.iter().position(|t| t.name == name) {
            return Ok(FrfInput {
                tyres: vec![i],
                delayed: false,
                label: format!("road under tyre {name}"),
            });
        }
        let axle: Vec<usize> = (0..model.tyres.len())
            .filter(|&i| model.tyres[i].axle == name)
            .collect();
        if !axle.is_empty() {
            return Ok(FrfInput {
                tyres: axle,
                delayed: true,
                label: format!("road under the {name} axle"),
            });
        }
        let mut names: Vec<String> = model.tyres.iter().map(|t| t.name.clone()).collect();
        for t in &model.tyres {
            if !names.contains(&t.axle) {
                names.push(t.axle.clone());
            }
        }
        bail!(
            "unknown input `{name}`: expected `all`, a tyre or an axle name: {}",
            names.join(", ")
        )
    }
}

/// What the response is measured on.
#[derive(Debug, Clone, PartialEq)]
pub enum OutputKind {
    /// Sum of the dynamic forces of these tyres.
    TyreForce(Vec<usize>),
    /// Acceleration of a DOF.
    Accel(usize),
    /// Vertical acceleration of a point on a body.
    Seat(Attach),
    /// Change of extension of a spring.
    Travel(usize),
    /// Displacement of a DOF.
    Disp(usize),
}

/// A parsed output name.
#[derive(Debug, Clone, PartialEq)]
pub struct FrfOutput {
    pub kind: OutputKind,
    /// The name as given, e.g. `tyre:front`.
    pub name: String,
    /// Unit of the output itself (N, m/s², m, rad/s²…); H is in this per m.
    pub unit: String,
}

fn dof_by_name(model: &Model, s: &str) -> Option<usize> {
    if let Some(i) = model.dofs.iter().position(|d| d.name == s) {
        return Some(i);
    }
    model.body_index(s).map(|b| model.bodies[b].heave)
}

impl FrfOutput {
    /// Every output name the model offers (seat points as a template).
    pub fn names(model: &Model) -> Vec<String> {
        let mut v = Vec::new();
        for t in &model.tyres {
            v.push(format!("tyre:{}", t.name));
        }
        for t in &model.tyres {
            let s = format!("tyre:{}", t.axle);
            if !v.contains(&s) {
                v.push(s);
            }
        }
        for b in &model.bodies {
            if b.role != BodyRole::Pavement {
                v.push(format!("accel:{}", b.name));
            }
        }
        for d in &model.dofs {
            if d.kind != DofKind::Heave {
                v.push(format!("accel:{}", d.name));
            }
        }
        for b in &model.bodies {
            if b.pitch.is_some() || b.roll.is_some() {
                v.push(format!("seat:{}@X,Y", b.name));
            }
        }
        for s in &model.springs {
            v.push(format!("travel:{}", s.name));
        }
        for b in &model.bodies {
            if b.role == BodyRole::Pavement {
                v.push(format!("pavement:{}", b.name));
            }
        }
        for d in &model.dofs {
            v.push(format!("disp:{}", d.name));
        }
        v
    }

    pub fn parse(model: &Model, spec: &str) -> anyhow::Result<Self> {
        let spec = spec.trim();
        let unknown = || {
            anyhow::anyhow!(
                "unknown output `{spec}`; this model offers: {}",
                Self::names(model).join(", ")
            )
        };
        let (kind, arg) = spec.split_once(':').ok_or_else(unknown)?;
        let out = |kind: OutputKind, unit: &str| {
            Ok(FrfOutput {
                kind,
                name: spec.to_string(),
                unit: unit.to_string(),
            })
        };
        match kind {
            "tyre" => {
                if let Some(i) = model.tyres.iter().position(|t| t.name == arg) {
                    return out(OutputKind::TyreForce(vec![i]), "N");
                }
                let ax: Vec<usize> = (0..model.tyres.len())
                    .filter(|&i| model.tyres[i].axle == arg)
                    .collect();
                if ax.is_empty() {
                    return Err(unknown());
                }
                out(OutputKind::TyreForce(ax), "N")
            }
            "accel" => {
                let i = dof_by_name(model, arg).ok_or_else(unknown)?;
                out(
                    OutputKind::Accel(i),
                    if model.dofs[i].kind == DofKind::Heave {
                        "m/s²"
                    } else {
                        "rad/s²"
                    },
                )
            }
            "disp" | "pavement" => {
                let i = dof_by_name(model, arg).ok_or_else(unknown)?;
                if kind == "pavement" && model.bodies[model.dofs[i].body].role != BodyRole::Pavement
                {
                    bail!(
                        "`{spec}`: body `{}` is not a pavement body; this model offers: {}",
                        model.bodies[model.dofs[i].body].name,
                        Self::names(model).join(", ")
                    );
                }
                out(OutputKind::Disp(i), model.dofs[i].kind.unit())
            }
            "travel" => {
                let i = model
                    .springs
                    .iter()
                    .position(|s| s.name == arg)
                    .ok_or_else(unknown)?;
                out(OutputKind::Travel(i), "m")
            }
            "seat" => {
                let (body, pos) = arg.split_once('@').with_context(|| format!("`{spec}`: expected seat:BODY@X,Y (m, vehicle frame), e.g. seat:body@2.0,0.5"))?;
                let b = model.body_index(body).ok_or_else(unknown)?;
                let (xs, ys) = pos.split_once(',').unwrap_or((pos, "0"));
                let x: f64 = xs
                    .trim()
                    .parse()
                    .with_context(|| format!("`{spec}`: x `{xs}` is not a number (m)"))?;
                let y: f64 = ys
                    .trim()
                    .parse()
                    .with_context(|| format!("`{spec}`: y `{ys}` is not a number (m)"))?;
                if !(x.is_finite() && y.is_finite()) {
                    bail!("`{spec}`: the seat position must be finite");
                }
                out(OutputKind::Seat(Attach::on(&model.bodies, b, x, y)), "m/s²")
            }
            _ => Err(unknown()),
        }
    }

    /// Unit of H = output per metre of road.
    pub fn frf_unit(&self) -> String {
        match self.unit.as_str() {
            "N" => "N/m".into(),
            "m" => "m/m".into(),
            // Parentheses only where the unit is a quotient itself.
            u if u.contains('/') => format!("({u})/m"),
            u => format!("{u}/m"),
        }
    }

    /// The time history of this output in a run (dynamic parts, relative to static).
    pub fn series(&self, model: &Model, run: &crate::solve::RunOutput) -> Vec<f64> {
        let n = run.len();
        match &self.kind {
            OutputKind::TyreForce(ts) => {
                let mut v = vec![0.0; n];
                for &i in ts {
                    for (a, f) in v.iter_mut().zip(run.tyres[i].dynamic_n()) {
                        *a += f;
                    }
                }
                v
            }
            OutputKind::Accel(i) => run.dofs[*i].acceleration.clone(),
            OutputKind::Disp(i) => run.dofs[*i].displacement.clone(),
            OutputKind::Travel(i) => run.springs[*i].travel_m.clone(),
            OutputKind::Seat(a) => {
                let _ = model;
                (0..n)
                    .map(|k| {
                        a.terms()
                            .iter()
                            .map(|&(i, c)| c * run.dofs[i].acceleration[k])
                            .sum()
                    })
                    .collect()
            }
        }
    }
}

/// The linear model bound to a speed, ready to evaluate H.
#[derive(Debug, Clone)]
pub struct FrfModel<'a> {
    pub model: &'a Model,
    pub lin: &'a LinearModel,
    /// Forward speed for the wheelbase delay, m/s.
    pub speed_mps: f64,
}

impl FrfModel<'_> {
    /// Road heights `U_i` at angular frequency `w` for `input`.
    fn road(&self, input: &FrfInput, w: f64) -> Vec<Complex<f64>> {
        let mut u = vec![Complex::new(0.0, 0.0); self.model.tyres.len()];
        for &i in &input.tyres {
            let lag = if input.delayed && self.speed_mps > 0.0 {
                self.model.tyres[i].lag_m / self.speed_mps
            } else {
                0.0
            };
            u[i] = Complex::from_polar(1.0, -w * lag);
        }
        u
    }

    /// Complex DOF response Q and road U at `f_hz`.
    pub fn dof_response(
        &self,
        input: &FrfInput,
        f_hz: f64,
    ) -> anyhow::Result<(DVector<Complex<f64>>, Vec<Complex<f64>>)> {
        let w = TAU * f_hz;
        let n = self.lin.m.nrows();
        let iw = Complex::new(0.0, w);
        let d = DMatrix::from_fn(n, n, |i, j| {
            Complex::new(
                self.lin.k[(i, j)] - w * w * self.lin.m[(i, j)],
                w * self.lin.c[(i, j)],
            )
        });
        let u = self.road(input, w);
        let nt = u.len();
        let rhs = DVector::from_fn(n, |i, _| {
            (0..nt)
                .map(|t| {
                    (Complex::new(self.lin.input_k[(i, t)], 0.0) + iw * self.lin.input_c[(i, t)])
                        * u[t]
                })
                .sum()
        });
        let q = d
            .lu()
            .solve(&rhs)
            .with_context(|| format!("the dynamic stiffness is singular at {f_hz} Hz"))?;
        Ok((q, u))
    }

    /// H(f) of `output` for `input` at `f_hz`.
    pub fn response(
        &self,
        input: &FrfInput,
        output: &FrfOutput,
        f_hz: f64,
    ) -> anyhow::Result<Complex<f64>> {
        let (q, u) = self.dof_response(input, f_hz)?;
        let iw = Complex::new(0.0, TAU * f_hz);
        let val = |a: &Attach| -> Complex<f64> { a.terms().iter().map(|&(i, c)| q[i] * c).sum() };
        Ok(match &output.kind {
            OutputKind::TyreForce(ts) => ts
                .iter()
                .map(|&i| {
                    let t = &self.model.tyres[i];
                    let zp = t.pavement.as_ref().map(val).unwrap_or_default();
                    let delta = u[i] + zp - val(&t.wheel);
                    delta * (Complex::new(t.stiffness_npm, 0.0) + iw * t.damping_nspm)
                })
                .sum(),
            OutputKind::Accel(i) => q[*i] * iw * iw,
            OutputKind::Disp(i) => q[*i],
            OutputKind::Travel(i) => {
                let s = &self.model.springs[*i];
                val(&s.upper) - val(&s.lower)
            }
            OutputKind::Seat(a) => val(a) * iw * iw,
        })
    }

    /// H on a frequency grid.
    pub fn frf(
        &self,
        input: &FrfInput,
        output: &FrfOutput,
        freq_hz: &[f64],
    ) -> anyhow::Result<Frf> {
        let h = freq_hz
            .iter()
            .map(|&f| self.response(input, output, f))
            .collect::<anyhow::Result<Vec<_>>>()?;
        Ok(Frf {
            output: output.name.clone(),
            unit: output.frf_unit(),
            input: input.label.clone(),
            freq_hz: freq_hz.to_vec(),
            h,
        })
    }
}

/// A frequency response on a grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Frf {
    pub output: String,
    /// Unit of H, e.g. `N/m`.
    pub unit: String,
    pub input: String,
    pub freq_hz: Vec<f64>,
    pub h: Vec<Complex<f64>>,
}

/// One row of an FRF for JSON/CSV.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrfPoint {
    pub frequency_hz: f64,
    pub magnitude: f64,
    pub magnitude_db: f64,
    pub phase_deg: f64,
}

impl Frf {
    pub fn magnitude(&self) -> Vec<f64> {
        self.h.iter().map(|z| z.norm()).collect()
    }
    /// `20 log10 |H|`, dB re 1 unit/m.
    pub fn magnitude_db(&self) -> Vec<f64> {
        self.h.iter().map(|z| 20.0 * z.norm().log10()).collect()
    }
    /// Phase, deg in (−180, 180].
    pub fn phase_deg(&self) -> Vec<f64> {
        self.h.iter().map(|z| z.arg().to_degrees()).collect()
    }
    pub fn points(&self) -> Vec<FrfPoint> {
        self.freq_hz
            .iter()
            .zip(&self.h)
            .map(|(&f, z)| FrfPoint {
                frequency_hz: f,
                magnitude: z.norm(),
                magnitude_db: 20.0 * z.norm().log10(),
                phase_deg: z.arg().to_degrees(),
            })
            .collect()
    }
}

/// `points` frequencies spaced logarithmically from `fmin` to `fmax`, Hz.
pub fn log_grid(fmin_hz: f64, fmax_hz: f64, points: usize) -> anyhow::Result<Vec<f64>> {
    if !(fmin_hz.is_finite() && fmin_hz > 0.0 && fmax_hz.is_finite() && fmax_hz > fmin_hz) {
        bail!("frequency range {fmin_hz}–{fmax_hz} Hz: need 0 < fmin < fmax");
    }
    if points < 2 {
        bail!("need at least 2 frequency points, got {points}");
    }
    // Each point is a complex linear solve: beyond this a run takes minutes
    // and no plot shows the difference.
    const MAX_POINTS: usize = 100_000;
    if points > MAX_POINTS {
        bail!("{points} frequency points: at most {MAX_POINTS}");
    }
    let (a, b) = (fmin_hz.ln(), fmax_hz.ln());
    Ok((0..points)
        .map(|i| (a + (b - a) * i as f64 / (points - 1) as f64).exp())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::modes::{LinearOptions, linearise_model};
    use crate::model::test_models::{quarter_car, sdof};

    #[test]
    fn frequency_grids_are_bounded() {
        assert_eq!(log_grid(1.0, 10.0, 100_000).unwrap().len(), 100_000);
        let e = log_grid(1.0, 10.0, 100_000_000).unwrap_err().to_string();
        assert!(e.contains("at most 100000"), "{e}");
        assert!(log_grid(1.0, 10.0, 1).is_err());
    }

    #[test]
    fn sdof_tyre_force_is_closed_form() {
        let (m, k) = (100.0, 1.0e5);
        let l = linearise_model(&sdof(m, k), &LinearOptions::default()).unwrap();
        let f = FrfModel {
            model: &l.model,
            lin: &l.lin,
            speed_mps: 10.0,
        };
        let inp = FrfInput::all(&l.model);
        let out = FrfOutput::parse(&l.model, "tyre:tyre").unwrap();
        for &fr in &[0.5, 3.0, 7.0, 40.0] {
            let w = TAU * fr;
            // z = k u / (k − m ω²); F = k (u − z) = −m ω² k / (k − m ω²) ... per unit u
            let expect = k * (1.0 - k / (k - m * w * w));
            let h = f.response(&inp, &out, fr).unwrap();
            assert!(
                (h.re - expect).abs() < 1e-9 * expect.abs() && h.im.abs() < 1e-9 * expect.abs(),
                "{fr}: {h} vs {expect}"
            );
        }
    }

    #[test]
    fn unknown_output_lists_names() {
        let m = quarter_car(300.0, 40.0, 2e4, 1500.0, 2e5, 100.0);
        let e = FrfOutput::parse(&m, "tyre:nope").unwrap_err().to_string();
        assert!(
            e.contains("tyre:tyre")
                && e.contains("accel:sprung")
                && e.contains("travel:suspension"),
            "{e}"
        );
        assert!(FrfOutput::parse(&m, "seat:sprung@1,x").is_err());
        assert!(FrfInput::parse(&m, Some("rear")).is_err());
        assert!(log_grid(10.0, 1.0, 5).is_err());
        let g = log_grid(0.1, 100.0, 4).unwrap();
        assert!((g[1] - 1.0).abs() < 1e-12 && (g[3] - 100.0).abs() < 1e-9);
    }
}
