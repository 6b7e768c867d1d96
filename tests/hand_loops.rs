//! roadrig's one model assembly against the hand-written loops the solver
//! benchmarks measure it against (`benches/common/hand_rk4.rs`): the loops
//! are independent implementations of the same vehicles, so that they
//! agree checks both the assembly and the benchmarks' references.

use std::path::Path;

use roadrig::preset::{self, Overrides};
use roadrig::solve::Simulation;

#[allow(dead_code)] // the bus loop is the benchmarks' alone
#[path = "../benches/common/hand_rk4.rs"]
mod hand;

/// The full truck (rigid body in heave, pitch and roll on four corners with
/// asymmetric dampers) over 2 km of its ISO road: each tyre's mean force
/// and rms dynamic force from roadrig and from the hand-written loop.
#[test]
fn full_truck_matches_the_hand_written_loop() {
    let p = preset::load(
        Path::new("presets/truck-full.toml"),
        &Overrides {
            set: vec!["run.distance_m=2000".into()],
            ..Default::default()
        },
    )
    .unwrap();
    let road = roadrig::run::build_road(&p).unwrap();
    let eq = Simulation::new(&p.model, &road, &p.settings)
        .unwrap()
        .equilibrium;
    let loads = &eq.tyre_loads_n;
    let hand = hand::full_truck(&p, &road, &eq.start_tyre_loads_n, loads);
    let run = roadrig::run::execute(&p).unwrap_or_else(|e| panic!("{}", e.error));
    for (i, t) in run.summary.tyres.iter().enumerate() {
        let (mean, rms_dynamic) = hand[i];
        // The two differ in how the road between grid points is read (a
        // few parts in 10⁶); a wrong sign, lever arm or damper branch moves
        // these by percents.
        let dyn_rel = (t.rms_dynamic_n - rms_dynamic).abs() / rms_dynamic;
        let mean_rel = (t.mean_n - mean).abs() / mean;
        assert!(
            dyn_rel < 1e-5 && mean_rel < 1e-7,
            "{}: roadrig mean {} N, rms dynamic {} N; hand loop {mean} N, {rms_dynamic} N",
            t.name,
            t.mean_n,
            t.rms_dynamic_n
        );
        assert!(
            rms_dynamic > 0.05 * loads[i],
            "{}: the road excites it",
            t.name
        );
    }
}
