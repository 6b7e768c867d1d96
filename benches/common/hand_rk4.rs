//! The electric-bus rear corner written out by hand: the reference the
//! solver benchmark (`benches/solver.rs`) and the process-level comparison
//! (`examples/hand_rk4.rs`) measure roadrig against.

use roadrig::model::DamperLaw;
use roadrig::preset::Preset;
use roadrig::road::Track;

/// The bus corner written out by hand: 2 DOF, RK4, tabulated damper, the
/// same road (sampled, linear interpolation); it returns the sum of the
/// wheel's height over the steps, so that nothing is optimised away.
#[allow(clippy::too_many_arguments)]
pub fn hand_rk4(
    ms: f64,
    mu: f64,
    ks: f64,
    kt: f64,
    ct: f64,
    damper: &DamperLaw,
    road: &Track,
    v: f64,
    dt: f64,
    steps: usize,
) -> f64 {
    let g = 9.81;
    let zu0 = -(ms + mu) * g / kt;
    let mut y = [zu0 - ms * g / ks, zu0, 0.0, 0.0]; // zs, zu, vs, vu
    let f = |t: f64, y: &[f64; 4]| {
        let (h, s) = road.eval(v * t);
        let fd = damper.force(y[2] - y[3]);
        let fs = ks * (y[0] - y[1]);
        let ft = (kt * (h - y[1]) + ct * (v * s - y[3])).max(0.0);
        [y[2], y[3], (-fs - fd) / ms - g, (fs + fd + ft) / mu - g]
    };
    let mut acc = 0.0;
    for i in 0..steps {
        let t = i as f64 * dt;
        let k1 = f(t, &y);
        let y2: [f64; 4] = std::array::from_fn(|j| y[j] + 0.5 * dt * k1[j]);
        let k2 = f(t + 0.5 * dt, &y2);
        let y3: [f64; 4] = std::array::from_fn(|j| y[j] + 0.5 * dt * k2[j]);
        let k3 = f(t + 0.5 * dt, &y3);
        let y4: [f64; 4] = std::array::from_fn(|j| y[j] + dt * k3[j]);
        let k4 = f(t + dt, &y4);
        for j in 0..4 {
            y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
        acc += y[1];
    }
    acc
}

/// [`hand_rk4`] for the bus corner of preset `p` (2 DOF: sprung body, then
/// wheel; one air spring of rate `ks` N/m, one damper, one tyre) on `road`,
/// over the preset's whole run.
pub fn bus_corner(p: &Preset, ks: f64, road: &Track) -> f64 {
    let (m, set) = (&p.model, &p.settings);
    hand_rk4(
        m.bodies[0].mass_kg,
        m.bodies[1].mass_kg,
        ks,
        m.tyres[0].stiffness_npm,
        m.tyres[0].damping_nspm,
        &m.dampers[0].law,
        road,
        set.speed_mps,
        set.dt_s,
        set.steps(),
    )
}
