//! The electric-bus rear corner written out by hand: the reference the
//! solver benchmark (`benches/solver.rs`) and the process-level comparison
//! (`examples/hand_rk4.rs`) measure roadrig against.

use roadrig::model::{DamperLaw, SpringLaw};
use roadrig::preset::Preset;
use roadrig::road::{Road, Side, Track};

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

/// One corner of the full truck for [`full_truck`]: the body's point at
/// lever arms (x, y) from its CG, a linear spring, a damper, and a tyre on
/// `track` at `lag_m` behind the front axle.
pub struct TruckCorner<'a> {
    pub x_m: f64,
    pub y_m: f64,
    pub wheel_kg: f64,
    pub spring_npm: f64,
    pub damper: &'a DamperLaw,
    pub tyre_npm: f64,
    pub tyre_nspm: f64,
    /// The tyre's load at rest at the start, N.
    pub start_n: f64,
    pub track: &'a Track,
    pub lag_m: f64,
}

/// The full truck written out by hand: a rigid body in heave, pitch and
/// roll on four wheels, RK4, in displacements from the static equilibrium
/// (linear springs: gravity and the static forces cancel), tyres that
/// never pull. It returns the sum over the steps of each corner's tyre
/// force and of its square (N, N²), the figures roadrig reports as mean
/// and rms, so that nothing is optimised away and the two can be compared.
#[allow(clippy::too_many_arguments)]
pub fn full_truck_loop(
    mass_kg: f64,
    pitch_kgm2: f64,
    roll_kgm2: f64,
    c: &[TruckCorner; 4],
    v: f64,
    dt: f64,
    steps: usize,
) -> ([f64; 4], [f64; 4]) {
    // y: body heave, pitch, roll, the wheels' heave; then their rates.
    type State = [f64; 14];
    // The static state stands on the road's first heights under the wheels.
    let h0: [f64; 4] = std::array::from_fn(|i| c[i].track.eval(-c[i].lag_m).0);
    let tyre_force = |t: f64, y: &State, i: usize| {
        let (h, s) = c[i].track.eval(v * t - c[i].lag_m);
        let f = c[i].start_n
            + c[i].tyre_npm * (h - h0[i] - y[3 + i])
            + c[i].tyre_nspm * (v * s - y[10 + i]);
        f.max(0.0)
    };
    let f = |t: f64, y: &State| {
        let mut d = [0.0; 14];
        d[..7].copy_from_slice(&y[7..]);
        let (mut heave, mut pitch, mut roll) = (0.0, 0.0, 0.0);
        for (i, c) in c.iter().enumerate() {
            let extension = y[0] + c.x_m * y[1] + c.y_m * y[2] - y[3 + i];
            let rate = y[7] + c.x_m * y[8] + c.y_m * y[9] - y[10 + i];
            let up = c.spring_npm * extension + c.damper.force(rate);
            heave -= up;
            pitch -= c.x_m * up;
            roll -= c.y_m * up;
            d[10 + i] = (up + tyre_force(t, y, i) - c.start_n) / c.wheel_kg;
        }
        d[7] = heave / mass_kg;
        d[8] = pitch / pitch_kgm2;
        d[9] = roll / roll_kgm2;
        d
    };
    let mut y: State = [0.0; 14];
    let (mut sum, mut sum_sq) = ([0.0; 4], [0.0; 4]);
    for i in 0..=steps {
        let t = i as f64 * dt;
        for j in 0..4 {
            let p = tyre_force(t, &y, j);
            sum[j] += p;
            sum_sq[j] += p * p;
        }
        if i == steps {
            break;
        }
        let k1 = f(t, &y);
        let y2: State = std::array::from_fn(|j| y[j] + 0.5 * dt * k1[j]);
        let k2 = f(t + 0.5 * dt, &y2);
        let y3: State = std::array::from_fn(|j| y[j] + 0.5 * dt * k2[j]);
        let k3 = f(t + 0.5 * dt, &y3);
        let y4: State = std::array::from_fn(|j| y[j] + dt * k3[j]);
        let k4 = f(t + dt, &y4);
        for j in 0..14 {
            y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
    }
    (sum, sum_sq)
}

/// [`full_truck_loop`] for the full truck of preset `p` (`truck-full.toml`:
/// the body, then four wheels; spring, damper and tyre `i` at wheel `i`)
/// on `road`, starting at rest with the tyre loads `start_n` (roadrig's
/// statics) over the preset's whole run: each tyre's mean force and rms
/// dynamic force about the static load `static_n` (N), as roadrig reports
/// them.
pub fn full_truck(p: &Preset, road: &Road, start_n: &[f64], static_n: &[f64]) -> [(f64, f64); 4] {
    let (m, set) = (&p.model, &p.settings);
    let body = &m.bodies[0];
    let corner = |i: usize| {
        let (spring, tyre) = (&m.springs[i], &m.tyres[i]);
        let SpringLaw::Linear { stiffness_npm, .. } = spring.law else {
            panic!("the full truck's springs are linear");
        };
        TruckCorner {
            x_m: spring.upper.x_m - body.position_m[0],
            y_m: spring.upper.y_m - body.position_m[1],
            wheel_kg: m.bodies[1 + i].mass_kg,
            spring_npm: stiffness_npm,
            damper: &m.dampers[i].law,
            tyre_npm: tyre.stiffness_npm,
            tyre_nspm: tyre.damping_nspm,
            start_n: start_n[i],
            track: match tyre.side {
                Side::Left => &road.left,
                Side::Right => &road.right,
            },
            lag_m: tyre.lag_m,
        }
    };
    let (sum, sum_sq) = full_truck_loop(
        body.mass_kg,
        body.pitch_inertia_kgm2.expect("the truck's body pitches"),
        body.roll_inertia_kgm2.expect("the truck's body rolls"),
        &std::array::from_fn(corner),
        set.speed_mps,
        set.dt_s,
        set.steps(),
    );
    let samples = (set.steps() + 1) as f64;
    std::array::from_fn(|i| {
        let p0 = static_n[i];
        // Σ(F − P)² from the sums of F and F².
        let dyn_sq = (sum_sq[i] - 2.0 * p0 * sum[i]) / samples + p0 * p0;
        (sum[i] / samples, dyn_sq.max(0.0).sqrt())
    })
}
