//! Rerun recordings: write, decode with Rerun's own decoder, compare with the
//! run output; serve the web viewer and the gRPC proxy on loopback.
#![cfg(feature = "rerun")]

use std::collections::{BTreeMap, BTreeSet};
use std::io::{Read as _, Write as _};
use std::os::unix::fs::FileTypeExt as _;
use std::path::Path;
use std::time::{Duration, Instant};

use re_chunk::Chunk;
use re_chunk::external::arrow::array::{Array, Float32Array, Float64Array, ListArray, StructArray};
use re_chunk::external::arrow::datatypes::DataType;
use re_log_encoding::DecoderApp;
use re_sdk::StoreKind;
use re_sdk::lenses::Selector;
use re_sdk::log::LogMsg;
use re_sdk_types::ComponentIdentifier;
use re_sdk_types::archetypes::{Scalars, SeriesLines, TextDocument, Transform3D};
use re_sdk_types::blueprint::archetypes::{
    ActiveVisualizers, ViewBlueprint, VisualizerInstruction,
};
use re_sdk_types::blueprint::components::{VisualizerComponentMapping, VisualizerInstructionId};
use roadrig::model::Model;
use roadrig::model::test_models::quarter_car;
use roadrig::record::rerun::{Recorder, RecordingInfo, RerunOptions, RerunTarget};
use roadrig::road::{Road, Track};
use roadrig::solve::output::RunOutput;

/// A plausible run: sines with incommensurate frequencies, a wheel hop in the middle.
fn synthetic(model: &Model, n: usize, dt: f64, speed: f64) -> RunOutput {
    let mut out = RunOutput::with_names(model);
    let w = |k: f64, i: usize| (k * i as f64 * dt).sin();
    out.set_time_s((0..n).map(|i| i as f64 * dt).collect());
    out.distance_m = out.time_s.iter().map(|t| t * speed).collect();
    out.static_q = vec![-0.05, -0.01];
    for (j, d) in out.dofs.iter_mut().enumerate() {
        let a = 0.01 * (j + 1) as f64;
        d.displacement = (0..n).map(|i| a * w(7.3 + j as f64, i)).collect();
        d.velocity = (0..n)
            .map(|i| a * 7.3 * w(7.3 + j as f64 + 0.5, i))
            .collect();
        d.acceleration = (0..n)
            .map(|i| a * 53.0 * w(7.3 + j as f64 + 1.0, i))
            .collect();
    }
    for t in &mut out.tyres {
        t.static_n = 4905.0;
        t.force_n = (0..n)
            .map(|i| (4905.0 + 3000.0 * w(11.1, i) + 2500.0 * w(71.9, i)).max(0.0))
            .collect();
        t.in_contact = t.force_n.iter().map(|&f| f > 0.0).collect();
        t.deflection_m = t.force_n.iter().map(|f| f / 2.0e5).collect();
        t.road_m = out
            .distance_m
            .iter()
            .map(|x| 0.01 * (x / 3.0).sin())
            .collect();
        t.road_effective_m = t.road_m.iter().map(|h| h * 0.9).collect();
        t.damping_power_w = (0..n).map(|i| 10.0 * w(13.0, i).powi(2)).collect();
        t.damping_energy_j = (0..n).map(|i| i as f64 * 1e-3).collect();
        t.road_work_j = (0..n).map(|i| i as f64 * 2e-3).collect();
    }
    for d in &mut out.dampers {
        d.velocity_mps = (0..n).map(|i| 0.2 * w(9.0, i)).collect();
        d.force_n = d.velocity_mps.iter().map(|v| 1500.0 * v).collect();
        d.power_w = d.velocity_mps.iter().map(|v| 1500.0 * v * v).collect();
        d.energy_j = (0..n).map(|i| i as f64 * 0.01).collect();
    }
    for s in &mut out.springs {
        s.travel_m = (0..n).map(|i| 0.03 * w(5.0, i)).collect();
        s.force_n = s.travel_m.iter().map(|x| 2e4 * x).collect();
    }
    let e = &mut out.energy;
    e.kinetic_j = (0..n).map(|i| 5.0 + 5.0 * w(3.0, i)).collect();
    e.potential_j = (0..n).map(|i| 5.0 - 5.0 * w(3.0, i)).collect();
    e.dissipated_j = (0..n).map(|i| i as f64 * 0.011).collect();
    e.work_j = (0..n).map(|i| i as f64 * 0.011 + 10.0).collect();
    e.residual_j = (0..n).map(|i| 1e-9 * w(1.0, i)).collect();
    out
}

fn model() -> Model {
    quarter_car(500.0, 50.0, 2e4, 1500.0, 2e5, 0.0)
}

fn info() -> RecordingInfo {
    RecordingInfo {
        preset: "test-quarter".into(),
        road: "sine 10 mm".into(),
        speed_mps: 10.0,
        dt_s: 1e-3,
        integrator: "rk4".into(),
        metrics_text: "# Metrics\n\nDLC 0.61".into(),
        // Shaped like `run --json`: summaries at the top, `metrics` in a
        // key of its own, arrays of named objects.
        metrics: serde_json::json!({
            "tyres": [{"name": "tyre", "dlc": 0.61, "max_n": 10405.0}],
            "energy": {"dissipated_j": 12.5},
            "metrics": {"comfort": {"awv_mps2": 1.25}, "energy": {"dissipated_j": 10.0}},
            "static_equilibrium": {"tyre_loads_n": [4905.0]},
            "note": "x",
        }),
        parameters_toml: "[vehicle]\nms = 500.0\n".into(),
        ..Default::default()
    }
}

fn road() -> Road {
    Road {
        left: Track::Sine {
            amplitude_m: 0.01,
            wavelength_m: 6.0 * std::f64::consts::PI,
            phase_rad: 0.0,
        },
        right: Track::Flat,
        label: "sine".into(),
    }
}

/// The full-rate series: one entity, one struct component.
const SERIES: &str = "/series";
const SERIES_COMPONENT: &str = "roadrig:series";

fn series_component() -> ComponentIdentifier {
    ComponentIdentifier::try_new(SERIES_COMPONENT).unwrap()
}

/// Field paths (`tyres.force.tyre_total`) of the leaves of a struct type.
fn leaves(dt: &DataType, prefix: &str, out: &mut Vec<String>) {
    match dt {
        DataType::Struct(fields) => {
            for f in fields {
                let p = if prefix.is_empty() {
                    f.name().clone()
                } else {
                    format!("{prefix}.{}", f.name())
                };
                leaves(f.data_type(), &p, out);
            }
        }
        _ => out.push(prefix.to_string()),
    }
}

#[derive(Default, Debug)]
struct Decoded {
    /// entity path -> chunks (recording stores only)
    chunks: BTreeMap<String, Vec<Chunk>>,
    /// entity path -> chunks of the blueprint stores
    blueprint: BTreeMap<String, Vec<Chunk>>,
    recordings: BTreeSet<String>,
    blueprints: usize,
    app_ids: BTreeSet<String>,
    names: Vec<String>,
    manifests: usize,
}

impl Decoded {
    fn rows(&self, path: &str) -> usize {
        self.chunks.get(path).map_or(0, |c| {
            c.iter()
                .filter(|c| !c.is_static())
                .map(|c| c.num_rows())
                .sum()
        })
    }

    /// (sim_time ns, row values) sorted by time, for a Scalars entity.
    fn scalars(&self, path: &str) -> Vec<(i64, Vec<f64>)> {
        let mut rows = vec![];
        for c in self
            .chunks
            .get(path)
            .unwrap_or_else(|| panic!("no entity {path}"))
        {
            let comp = Scalars::descriptor_scalars().component;
            if c.components().get_array(comp).is_none() {
                continue;
            }
            let times: Vec<i64> = if c.is_static() {
                vec![i64::MIN; c.num_rows()]
            } else {
                c.timelines()
                    .get(&"sim_time".into())
                    .expect("sim_time")
                    .times_raw()
                    .to_vec()
            };
            for (t, v) in times.into_iter().zip(c.iter_slices::<f64>(comp)) {
                rows.push((t, v.to_vec()));
            }
        }
        rows.sort_by_key(|r| r.0);
        rows
    }

    /// The `/series` chunks with data.
    fn series_chunks(&self) -> Vec<&Chunk> {
        self.chunks
            .get(SERIES)
            .map(|c| {
                c.iter()
                    .filter(|c| c.components().get_array(series_component()).is_some())
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Leaves of the `/series` struct (`tyres.force.tyre_total`), in order.
    fn series_fields(&self) -> Vec<String> {
        let mut out = vec![];
        if let Some(c) = self.series_chunks().first() {
            let list = c.components().get_array(series_component()).unwrap();
            leaves(list.values().data_type(), "", &mut out);
        }
        out
    }

    /// (sim_time ns, value) of one leaf of `/series` (`tyres.force.tyre_total`, a leading `.` allowed), by time.
    fn series(&self, field: &str) -> Vec<(i64, f64)> {
        let mut rows = vec![];
        for c in self.series_chunks() {
            let list = c.components().get_array(series_component()).unwrap();
            // One struct per row.
            assert_eq!(list.values().len(), c.num_rows());
            let mut a = list.values().clone();
            for part in field.trim_start_matches('.').split('.') {
                let st = a.as_any().downcast_ref::<StructArray>().expect("struct");
                a = st
                    .column_by_name(part)
                    .unwrap_or_else(|| panic!("no field {field}"))
                    .clone();
            }
            // 64-bit values, or 32-bit with `--rrd-f32`.
            let v: Vec<f64> = match a.as_any().downcast_ref::<Float64Array>() {
                Some(v) => v.values().to_vec(),
                None => a
                    .as_any()
                    .downcast_ref::<Float32Array>()
                    .expect("f64 or f32 leaf")
                    .values()
                    .iter()
                    .map(|&x| x as f64)
                    .collect(),
            };
            let times = c.timelines().get(&"sim_time".into()).expect("sim_time");
            rows.extend(times.times_raw().iter().copied().zip(v));
        }
        rows.sort_by_key(|r| r.0);
        rows
    }

    /// What the viewer plots for a selector: Rerun's own selector engine run on `/series`, by time.
    fn series_via_selector(&self, selector: &str) -> Vec<(i64, f64)> {
        let sel = Selector::parse(selector).unwrap_or_else(|e| panic!("{selector}: {e}"));
        let mut rows = vec![];
        for c in self.series_chunks() {
            let list: &ListArray = c.components().get_array(series_component()).unwrap();
            let got = sel
                .execute_per_row(list)
                .unwrap_or_else(|e| panic!("{selector}: {e}"))
                .expect("selector result");
            assert_eq!(got.len(), c.num_rows());
            let times = c.timelines().get(&"sim_time".into()).expect("sim_time");
            for (k, t) in times.times_raw().iter().enumerate() {
                let row = got.value(k);
                assert_eq!(row.len(), 1, "{selector}: one value per row");
                let v = match row.as_any().downcast_ref::<Float64Array>() {
                    Some(v) => v.value(0),
                    None => row
                        .as_any()
                        .downcast_ref::<Float32Array>()
                        .expect("f64 or f32")
                        .value(0) as f64,
                };
                rows.push((*t, v));
            }
        }
        rows.sort_by_key(|r| r.0);
        rows
    }

    /// Time-series views of the default layout that plot `/series`:
    /// view name -> (legend name, selector) per visualizer, in the view's order.
    fn series_views(&self) -> BTreeMap<String, Vec<(String, String)>> {
        let mut views = BTreeMap::new();
        for (path, chunks) in &self.blueprint {
            let parts: Vec<&str> = path.trim_start_matches('/').split('/').collect();
            if parts.len() != 2 || parts[0] != "view" {
                continue;
            }
            let base = format!("{path}/ViewContents/overrides{SERIES}/visualizers");
            let Some(base_chunks) = self.blueprint.get(&base) else {
                continue;
            };
            let name: String = chunks
                .iter()
                .flat_map(|c| {
                    c.iter_slices::<String>(ViewBlueprint::descriptor_display_name().component)
                        .flatten()
                        .map(|s| s.to_string())
                        .collect::<Vec<_>>()
                })
                .last()
                .expect("view name");
            let ids: Vec<String> = base_chunks
                .iter()
                .flat_map(|c| {
                    c.iter_component::<VisualizerInstructionId>(
                        ActiveVisualizers::descriptor_instruction_ids().component,
                    )
                    .flat_map(|b| b.iter().map(|id| id.to_string()).collect::<Vec<_>>())
                    .collect::<Vec<_>>()
                })
                .collect();
            let mut list = vec![];
            for id in ids {
                let vc = &self.blueprint[&format!("{base}/{id}")];
                let mut legend = None;
                let mut selector = None;
                for c in vc {
                    for n in c
                        .iter_slices::<String>(SeriesLines::descriptor_names().component)
                        .flatten()
                    {
                        legend = Some(n.to_string());
                    }
                    for maps in c.iter_component::<VisualizerComponentMapping>(
                        VisualizerInstruction::descriptor_component_map().component,
                    ) {
                        for m in maps.iter() {
                            let m = &m.0;
                            if m.target.as_str() == Scalars::descriptor_scalars().component.as_str()
                            {
                                assert_eq!(
                                    m.source_component.as_ref().map(|s| s.as_str()),
                                    Some(SERIES_COMPONENT)
                                );
                                selector = m.selector.as_ref().map(|s| s.to_string());
                            }
                        }
                    }
                }
                list.push((legend.expect("legend name"), selector.expect("selector")));
            }
            views.insert(name, list);
        }
        views
    }

    /// Every series view's selectors give, through Rerun's selector engine,
    /// the same values as the struct field they name, and every leaf is plotted.
    fn check_views_plot_every_series(&self) -> BTreeMap<String, Vec<(String, String)>> {
        let views = self.series_views();
        assert!(!views.is_empty(), "no series views");
        let mut plotted = BTreeSet::new();
        for (view, list) in &views {
            assert!(!list.is_empty(), "{view}");
            for (legend, sel) in list {
                let via = self.series_via_selector(sel);
                let direct = self.series(sel);
                assert!(!via.is_empty(), "{view}: {legend} {sel}");
                assert!(
                    via.len() == direct.len()
                        && via
                            .iter()
                            .zip(&direct)
                            .all(|(a, b)| a.0 == b.0 && a.1.to_bits() == b.1.to_bits()),
                    "{view}: {legend} {sel}"
                );
                plotted.insert(sel.trim_start_matches('.').to_string());
            }
        }
        for f in self.series_fields() {
            assert!(plotted.contains(&f), "{f} is in no view");
        }
        views
    }

    fn distance(&self, path: &str) -> Vec<i64> {
        let mut d: Vec<i64> = self.chunks[path]
            .iter()
            .filter(|c| !c.is_static())
            .flat_map(|c| {
                c.timelines()
                    .get(&"distance_mm".into())
                    .expect("the distance timeline, in millimetres by its name")
                    .times_raw()
                    .to_vec()
            })
            .collect();
        d.sort();
        d
    }

    fn text(&self, path: &str) -> String {
        let comp = TextDocument::descriptor_text().component;
        self.chunks[path]
            .iter()
            .flat_map(|c| {
                c.iter_slices::<String>(comp)
                    .flatten()
                    .map(|s| s.to_string())
                    .collect::<Vec<_>>()
            })
            .collect()
    }
}

fn decode(path: &Path) -> Decoded {
    let f = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut it = DecoderApp::decode_lazy(f);
    let mut d = Decoded::default();
    for msg in &mut it {
        match msg.expect("decodes") {
            LogMsg::SetStoreInfo(info) => {
                let id = &info.info.store_id;
                d.app_ids.insert(id.application_id().to_string());
                match id.kind() {
                    StoreKind::Recording => {
                        d.recordings.insert(id.recording_id().to_string());
                    }
                    StoreKind::Blueprint => d.blueprints += 1,
                }
            }
            LogMsg::ArrowMsg(id, arrow) => {
                let chunk = Chunk::from_arrow_msg(&arrow).expect("chunk");
                if id.kind() == StoreKind::Blueprint {
                    d.blueprint
                        .entry(chunk.entity_path().to_string())
                        .or_default()
                        .push(chunk);
                } else if id.kind() == StoreKind::Recording {
                    let comp = re_sdk::RecordingInfo::descriptor_name().component;
                    for n in chunk.iter_slices::<String>(comp).flatten() {
                        d.names.push(n.to_string());
                    }
                    d.chunks
                        .entry(chunk.entity_path().to_string())
                        .or_default()
                        .push(chunk);
                }
            }
            LogMsg::BlueprintActivationCommand(_) => {}
        }
    }
    d.manifests = it.rrd_manifests().expect("footer").len();
    d
}

fn write(path: &Path, out: &RunOutput, opts: &RerunOptions) -> Duration {
    let t0 = Instant::now();
    let rec = Recorder::open(&RerunTarget::File(path.to_path_buf()), "fallback").unwrap();
    rec.log_run(&model(), &road(), out, &info(), opts).unwrap();
    rec.finish().unwrap();
    t0.elapsed()
}

#[test]
fn file_roundtrip_matches_run_output() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.rrd");
    let n = 5_001; // 5 s at 1 ms
    let out = synthetic(&model(), n, 1e-3, 10.0);
    // 64-bit values: every number exactly as the run produced it.
    let exact = RerunOptions {
        f32: false,
        ..Default::default()
    };
    write(&path, &out, &exact);
    let d = decode(&path);

    assert_eq!(d.app_ids, BTreeSet::from(["roadrig".to_string()]));
    assert_eq!(d.recordings.len(), 1);
    assert!(d.blueprints >= 1, "default blueprint stored in the file");
    assert!(d.manifests >= 1, "footer written");
    assert!(
        d.names
            .iter()
            .any(|n| n == "test-quarter, sine 10 mm, 36 km/h"),
        "{:?}",
        d.names
    );

    let expected = [
        "/series",
        "/tyres/contact",
        "/tyres/static_load/tyre",
        "/run/info",
        "/run/metrics",
        "/run/parameters",
        "/metrics/tyres/tyre/dlc",
        "/metrics/tyres/tyre/max_n",
        "/metrics/comfort/awv_mps2",
        "/metrics/energy/dissipated_j",
        "/metrics/energy_ledger/dissipated_j",
        "/metrics/static_equilibrium/tyre_loads_n/0",
        "/scene",
        "/scene/vehicle",
        "/scene/vehicle/bodies/sprung",
        "/scene/vehicle/bodies/unsprung",
        "/scene/vehicle/springs",
        "/scene/vehicle/dampers",
        "/scene/vehicle/wheels/tyre",
        "/scene/vehicle/tyre_forces",
        "/scene/vehicle/road/left",
    ];
    let have: BTreeSet<&str> = d.chunks.keys().map(|s| s.as_str()).collect();
    for e in expected {
        assert!(have.contains(e), "missing {e}; have {have:?}");
    }
    assert!(
        !have.contains("/scene/vehicle/road/right"),
        "no right track for a single-track vehicle"
    );
    assert!(
        !have.contains("/tyres/force") && !have.contains("/bodies/heave/displacement"),
        "one entity for all full-rate series: {have:?}"
    );

    // Full-rate series: one row per sample, values exact, in the documented struct.
    assert_eq!(d.rows(SERIES), n);
    assert_eq!(
        d.series_fields(),
        [
            "bodies.heave.displacement.sprung",
            "bodies.heave.displacement.unsprung",
            "bodies.heave.velocity.sprung",
            "bodies.heave.velocity.unsprung",
            "bodies.heave.acceleration.sprung",
            "bodies.heave.acceleration.unsprung",
            "tyres.force.tyre_total",
            "tyres.force.tyre_dynamic",
            "tyres.vertical.tyre_deflection",
            "tyres.vertical.tyre_road",
            "tyres.vertical.tyre_effective_road",
            "suspension.travel.suspension",
            "suspension.force.suspension_spring",
            "suspension.force.suspension_damper",
            "suspension.damper_velocity.suspension",
            "energy.power.suspension_damper",
            "energy.power.tyre_tyre_damping",
            "energy.ledger.kinetic",
            "energy.ledger.potential",
            "energy.ledger.dissipated",
            "energy.ledger.work",
            "energy.ledger.residual",
            "energy.ledger.suspension_damper",
            "energy.ledger.tyre_tyre_damping",
            "energy.ledger.tyre_road_work",
        ]
    );
    let t = &out.tyres[0];
    let col = |f: &str| -> Vec<f64> {
        let s = d.series(f);
        assert_eq!(s.len(), n, "{f}");
        s.into_iter().map(|r| r.1).collect()
    };
    let f = d.series("tyres.force.tyre_total");
    for &i in &[0, 1, 1234, n - 1] {
        assert_eq!(f[i].0, (out.time_s[i] * 1e9).round() as i64);
    }
    let e = &out.energy;
    let dmp = &out.dampers[0];
    let spr = &out.springs[0];
    let dyn_n: Vec<f64> = t.dynamic_n().collect();
    for (field, want) in [
        (
            "bodies.heave.displacement.sprung",
            &out.dofs[0].displacement,
        ),
        (
            "bodies.heave.displacement.unsprung",
            &out.dofs[1].displacement,
        ),
        ("bodies.heave.velocity.unsprung", &out.dofs[1].velocity),
        (
            "bodies.heave.acceleration.sprung",
            &out.dofs[0].acceleration,
        ),
        (
            "bodies.heave.acceleration.unsprung",
            &out.dofs[1].acceleration,
        ),
        ("tyres.force.tyre_total", &t.force_n),
        ("tyres.force.tyre_dynamic", &dyn_n),
        ("tyres.vertical.tyre_deflection", &t.deflection_m),
        ("tyres.vertical.tyre_road", &t.road_m),
        ("tyres.vertical.tyre_effective_road", &t.road_effective_m),
        ("suspension.travel.suspension", &spr.travel_m),
        ("suspension.force.suspension_spring", &spr.force_n),
        ("suspension.force.suspension_damper", &dmp.force_n),
        ("suspension.damper_velocity.suspension", &dmp.velocity_mps),
        ("energy.power.suspension_damper", &dmp.power_w),
        ("energy.power.tyre_tyre_damping", &t.damping_power_w),
        ("energy.ledger.kinetic", &e.kinetic_j),
        ("energy.ledger.potential", &e.potential_j),
        ("energy.ledger.dissipated", &e.dissipated_j),
        ("energy.ledger.work", &e.work_j),
        ("energy.ledger.residual", &e.residual_j),
        ("energy.ledger.suspension_damper", &dmp.energy_j),
        ("energy.ledger.tyre_tyre_damping", &t.damping_energy_j),
        ("energy.ledger.tyre_road_work", &t.road_work_j),
    ] {
        assert_eq!(col(field), want[..n], "{field}");
    }
    assert_eq!(dyn_n[1234], t.force_n[1234] - 4905.0);
    let dist = d.distance(SERIES);
    assert_eq!(dist[2500], (out.distance_m[2500] * 1000.0).round() as i64);

    // The default layout: panels grouped by meaning, each series under its legend name,
    // plotted from its struct field (checked with Rerun's own selector engine).
    let views = d.check_views_plot_every_series();
    let legends = |v: &str| -> Vec<&str> {
        views
            .get(v)
            .unwrap_or_else(|| panic!("no view {v}: {:?}", views.keys()))
            .iter()
            .map(|(l, _)| l.as_str())
            .collect()
    };
    assert_eq!(legends("Tyre forces (N)"), ["tyre total", "tyre dynamic"]);
    assert_eq!(
        views["Tyre forces (N)"][0].1, ".tyres.force.tyre_total",
        "selector"
    );
    assert_eq!(
        legends("Tyre deflection, road at wheels (m)"),
        ["tyre deflection", "tyre road", "tyre effective road"]
    );
    assert_eq!(
        legends("Body heave (m)"),
        ["sprung.heave", "unsprung.heave"]
    );
    assert_eq!(
        legends("Spring and damper forces (N)"),
        ["suspension spring", "suspension damper"]
    );
    assert_eq!(
        legends("Energy ledger (J)"),
        [
            "kinetic",
            "potential",
            "dissipated",
            "work",
            "residual",
            "suspension damper",
            "tyre tyre damping",
            "tyre road work"
        ]
    );
    assert!(
        !views.contains_key("Pitch (rad)"),
        "no pitch DOF, no pitch panel"
    );

    // Contact: first, last and every change.
    let c = &out.tyres[0].in_contact;
    let changes = (1..n).filter(|&i| c[i] != c[i - 1]).count();
    assert!(changes >= 2, "the synthetic run hops");
    let contact = d.scalars("/tyres/contact");
    assert_eq!(contact.len(), changes + 2);
    for (t, v) in &contact {
        let i = (*t as f64 / 1e6).round() as usize;
        assert_eq!(v[0], if c[i] { 1.0 } else { 0.0 });
    }

    // Static metric scalars and documents.
    assert_eq!(
        d.scalars("/metrics/tyres/tyre/dlc"),
        vec![(i64::MIN, vec![0.61])]
    );
    // The JSON's `metrics` object is not one level more (`/metrics/metrics/…`),
    // and the ledger's totals, which share its key `energy`, are kept.
    assert!(
        !have.iter().any(|e| e.starts_with("/metrics/metrics")),
        "{have:?}"
    );
    assert_eq!(d.scalars("/metrics/energy/dissipated_j")[0].1, vec![10.0]);
    assert_eq!(
        d.scalars("/metrics/energy_ledger/dissipated_j")[0].1,
        vec![12.5]
    );
    assert_eq!(d.scalars("/tyres/static_load/tyre")[0].1, vec![4905.0]);
    assert!(!have.contains("/metrics/note"), "only numeric leaves");
    assert_eq!(d.text("/run/metrics"), "# Metrics\n\nDLC 0.61");
    assert!(d.text("/run/parameters").contains("ms = 500.0"));
    assert!(d.text("/run/info").contains("rk4"));

    // 3D scene at ~60 frames per simulated second (5 s -> 301 frames).
    let frames = d.rows("/scene/vehicle/bodies/sprung");
    assert!((300..=302).contains(&frames), "{frames}");
    let tr = Transform3D::descriptor_translation().component;
    let sprung_z: Vec<[f32; 3]> = d.chunks["/scene/vehicle/bodies/sprung"]
        .iter()
        .filter(|c| !c.is_static())
        .flat_map(|c| {
            c.iter_slices::<[f32; 3]>(tr)
                .flat_map(|s| s.to_vec())
                .collect::<Vec<_>>()
        })
        .collect();
    assert_eq!(sprung_z.len(), frames);
    assert!((sprung_z[0][2] as f64 - 1.0 - out.dofs[0].displacement[0]).abs() < 1e-6);
    // The road window is drawn in the vehicle frame at every scene frame.
    assert_eq!(d.rows("/scene/vehicle/road/left"), frames);
}

#[test]
fn decimation_and_scene_rate() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dec.rrd");
    let n = 10_000;
    let out = synthetic(&model(), n, 1e-3, 10.0);
    write(
        &path,
        &out,
        &RerunOptions {
            scene_fps: 25.0,
            decimate: 3,
            f32: false,
        },
    );
    let d = decode(&path);
    assert_eq!(d.rows(SERIES), n.div_ceil(3));
    let f = d.series("tyres.force.tyre_total");
    assert_eq!(f.len(), n.div_ceil(3));
    assert_eq!(f[5].1, out.tyres[0].force_n[15]);
    assert_eq!(f[5].0, (out.time_s[15] * 1e9).round() as i64);
    let frames = d.rows("/scene/vehicle");
    assert!((250..=252).contains(&frames), "{frames}");

    // Where the last sample is off the decimation's grid it is logged too:
    // the plots reach the run's end.
    write(
        &path,
        &out,
        &RerunOptions {
            scene_fps: 25.0,
            decimate: 7,
            f32: false,
        },
    );
    let f = decode(&path).series("tyres.force.tyre_total");
    assert_eq!(f.len(), n.div_ceil(7) + 1);
    let last = f.last().unwrap();
    assert_eq!(last.0, (out.time_s[n - 1] * 1e9).round() as i64);
    assert_eq!(last.1, out.tyres[0].force_n[n - 1]);
}

#[test]
fn partial_run_is_complete_and_readable() {
    // A run that failed part-way: the solver stopped mid-sample, one series is longer.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("partial.rrd");
    let mut out = synthetic(&model(), 3_000, 1e-3, 10.0);
    out.tyres[0].force_n.push(f64::NAN);
    out.dofs[1].acceleration.truncate(2_999);
    out.dofs[1].acceleration[2_998] = f64::NAN;
    write(&path, &out, &RerunOptions::default());
    let d = decode(&path);
    assert!(d.manifests >= 1);
    assert_eq!(d.rows(SERIES), 2_999);
    assert!(
        d.series("bodies.heave.acceleration.unsprung")[2_998]
            .1
            .is_nan()
    );

    // Empty output (failed before the first sample): documents only, still a valid file.
    let path = dir.path().join("empty.rrd");
    write(
        &path,
        &RunOutput::with_names(&model()),
        &RerunOptions::default(),
    );
    let d = decode(&path);
    assert!(d.manifests >= 1);
    assert!(d.chunks.contains_key("/run/metrics"));
    assert_eq!(d.rows(SERIES), 0);
}

#[test]
fn several_runs_in_one_file_are_separate_recordings() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("two.rrd");
    let out = synthetic(&model(), 1_000, 1e-3, 10.0);
    let rec = Recorder::open(&RerunTarget::File(path.clone()), "x").unwrap();
    rec.log_run(&model(), &road(), &out, &info(), &RerunOptions::default())
        .unwrap();
    let mut i2 = info();
    i2.speed_mps = 20.0;
    rec.log_run(&model(), &road(), &out, &i2, &RerunOptions::default())
        .unwrap();
    assert_eq!(rec.runs(), 2);
    rec.finish().unwrap();
    let d = decode(&path);
    assert_eq!(d.recordings.len(), 2);
    assert_eq!(d.rows(SERIES), 2_000);
    assert!(
        d.names.iter().any(|n| n.ends_with("72 km/h")),
        "{:?}",
        d.names
    );
}

/// A recording is written to `FILE.rrd.partial` and renamed when it is
/// complete: a recorder dropped before (a command that failed) leaves an
/// existing `FILE.rrd` as it was, and removes its partial file.
#[test]
fn a_recording_replaces_the_file_only_when_complete() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.rrd");
    let partial = dir.path().join("run.rrd.partial");
    let out = synthetic(&model(), 1_000, 1e-3, 10.0);
    write(&path, &out, &RerunOptions::default());
    let first = std::fs::read(&path).unwrap();
    assert!(!partial.exists(), "renamed when complete");
    // Interrupted: opened, logged, never finished.
    let rec = Recorder::open(&RerunTarget::File(path.clone()), "x").unwrap();
    rec.log_run(&model(), &road(), &out, &info(), &RerunOptions::default())
        .unwrap();
    assert!(partial.exists(), "written beside the file while it runs");
    drop(rec);
    assert!(!partial.exists(), "an unfinished recording is removed");
    assert_eq!(
        std::fs::read(&path).unwrap(),
        first,
        "the old file is whole"
    );
    // The next complete recording replaces both.
    write(&path, &out, &RerunOptions::default());
    assert!(!partial.exists());
    assert_eq!(decode(&path).rows(SERIES), 1_000);
}

#[test]
fn unwritable_path_fails_in_open() {
    let dir = tempfile::tempdir().unwrap();
    let e = Recorder::open(
        &RerunTarget::File(dir.path().join("no/such/dir/run.rrd")),
        "x",
    )
    .unwrap_err();
    assert!(format!("{e:#}").contains("run.rrd"), "{e:#}");
    assert!(Recorder::open(&RerunTarget::File(dir.path().to_path_buf()), "x").is_err());
    assert!(Recorder::open(&RerunTarget::Connect(Some("not a url ::".into())), "x").is_err());
}

/// Minimal HTTP/1.1 request on loopback; returns (status line, headers, body bytes read within the deadline).
fn http(
    addr: &str,
    request: &[u8],
    want_body: usize,
    deadline: Duration,
) -> (String, String, Vec<u8>) {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    s.write_all(request).unwrap();
    let t0 = Instant::now();
    let mut buf = Vec::new();
    let mut tmp = [0u8; 65536];
    while t0.elapsed() < deadline {
        match s.read(&mut tmp) {
            Ok(0) => break,
            Ok(k) => buf.extend_from_slice(&tmp[..k]),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(e) => panic!("{e}"),
        }
        if let Some(h) = buf.windows(4).position(|w| w == b"\r\n\r\n")
            && buf.len() >= (h + 4).saturating_add(want_body)
        {
            break;
        }
    }
    let h = buf
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("HTTP response headers");
    let head = String::from_utf8_lossy(&buf[..h]).to_string();
    let (status, headers) = head.split_once("\r\n").unwrap_or((&head, ""));
    (
        status.to_string(),
        headers.to_lowercase(),
        buf[h + 4..].to_vec(),
    )
}

#[cfg(feature = "web")]
#[test]
fn serve_hosts_web_viewer_and_grpc_proxy() {
    let rec_target = RerunTarget::Serve {
        web_port: 0,
        grpc_port: 0,
    };
    let rec = Recorder::open(&rec_target, "served").unwrap();
    let url = rec.url().expect("viewer url");
    assert!(url.starts_with("http://127.0.0.1:"), "{url}");
    let (web_addr, query) = url.trim_start_matches("http://").split_once('/').unwrap();
    assert!(
        query.starts_with("?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A"),
        "{url}"
    );
    assert!(query.ends_with("%2Fproxy"), "{url}");
    let grpc_port: u16 = query
        .trim_start_matches("?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A")
        .trim_end_matches("%2Fproxy")
        .parse()
        .unwrap();
    // Ports asked as 0 come from below the kernel's ephemeral range, which
    // no `bind` to port 0 or outgoing connection takes between roadrig's
    // check of a port and the gRPC server's bind.
    if let Ok(range) = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range") {
        let low: u16 = range.split_whitespace().next().unwrap().parse().unwrap();
        let web_port: u16 = web_addr.rsplit(':').next().unwrap().parse().unwrap();
        if low > 11_000 {
            assert!(
                grpc_port < low && web_port < low,
                "{grpc_port}, {web_port}: not below {low}"
            );
        }
    }

    let out = synthetic(&model(), 2_000, 1e-3, 10.0);
    rec.log_run(&model(), &road(), &out, &info(), &RerunOptions::default())
        .unwrap();

    // The viewer page and its wasm.
    let (status, _, body) = http(
        web_addr,
        format!("GET /{query} HTTP/1.1\r\nHost: {web_addr}\r\nConnection: close\r\n\r\n")
            .as_bytes(),
        usize::MAX,
        Duration::from_secs(10),
    );
    assert!(status.contains(" 200"), "{status}");
    let html = String::from_utf8_lossy(&body);
    assert!(
        html.contains("<html") || html.contains("<!DOCTYPE html"),
        "{html}"
    );
    let wasm_name = "re_viewer_bg.wasm";
    let (status, headers, body) = http(
        web_addr,
        format!("GET /{wasm_name} HTTP/1.1\r\nHost: {web_addr}\r\nConnection: close\r\n\r\n")
            .as_bytes(),
        4,
        Duration::from_secs(10),
    );
    assert!(status.contains(" 200"), "{status}");
    assert!(headers.contains("application/wasm"), "{headers}");
    // Chunked transfer encoding: "<hex size>\r\n<data>".
    let body = if headers.contains("transfer-encoding: chunked") {
        let k = body.windows(2).position(|w| w == b"\r\n").unwrap();
        body[k + 2..].to_vec()
    } else {
        body
    };
    assert_eq!(&body[..4], b"\0asm");

    // gRPC-web over HTTP/1.1: ReadMessages streams back what was logged.
    let grpc_addr = format!("127.0.0.1:{grpc_port}");
    let frame = [0u8, 0, 0, 0, 0]; // uncompressed, empty ReadMessagesRequest
    let req = format!(
        "POST /rerun.sdk_comms.v1alpha1.MessageProxyService/ReadMessages HTTP/1.1\r\nHost: {grpc_addr}\r\nContent-Type: application/grpc-web+proto\r\nX-Grpc-Web: 1\r\nAccept: application/grpc-web+proto\r\nContent-Length: {}\r\n\r\n",
        frame.len()
    );
    let mut bytes = req.into_bytes();
    bytes.extend_from_slice(&frame);
    let (status, headers, body) = http(&grpc_addr, &bytes, 1024, Duration::from_secs(10));
    assert!(status.contains(" 200"), "{status} {headers}");
    assert!(headers.contains("application/grpc-web"), "{headers}");
    assert!(
        body.len() >= 1024,
        "streamed {} bytes of messages",
        body.len()
    );
    rec.finish().unwrap();
}

/// `roadrig run --rrd --csv`: the recording holds the same numbers as the CSV.
#[test]
fn cli_rrd_matches_csv() {
    let dir = tempfile::tempdir().unwrap();
    let (rrd, csv) = (dir.path().join("bus.rrd"), dir.path().join("bus.csv"));
    let preset = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/presets/bus-electric-rear.toml"
    );
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .args([
            "run",
            preset,
            "--duration",
            "2",
            "--dt",
            "0.001",
            "--speed",
            "40km/h",
            "-q",
            "--rrd-f64",
            "--rrd",
        ])
        .arg(&rrd)
        .arg("--csv")
        .arg(&csv)
        .env("HOME", dir.path())
        .status()
        .unwrap();
    assert!(st.success());
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|x| x.parse::<f64>().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let col = |name: &str| -> Vec<f64> {
        let k = header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("no CSV column {name}: {header:?}"));
        rows.iter().map(|r| r[k]).collect()
    };
    let d = decode(&rrd);
    assert!(d.manifests >= 1);
    let n = rows.len();
    assert_eq!(d.rows(SERIES), n);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-12);
    let check = |field: &str, column: &str| {
        let got = d.series(field);
        let want = col(column);
        assert_eq!(got.len(), n, "{field}");
        for i in [0, 1, n / 3, n / 2, n - 1] {
            assert!(
                close(got[i].1, want[i]),
                "{field} vs {column} at {i}: {} vs {}",
                got[i].1,
                want[i]
            );
        }
    };
    let time = col("time_s");
    let f = d.series("tyres.force.tyre_total");
    for i in [0, n / 2, n - 1] {
        assert_eq!(f[i].0, (time[i] * 1e9).round() as i64);
    }
    check("tyres.force.tyre_total", "tyre.tyre.force_n");
    check("tyres.force.tyre_dynamic", "tyre.tyre.dynamic_n");
    check("tyres.vertical.tyre_deflection", "tyre.tyre.deflection_m");
    check("tyres.vertical.tyre_road", "tyre.tyre.road_m");
    check(
        "bodies.heave.displacement.sprung",
        "sprung.heave.displacement_m",
    );
    check("bodies.heave.velocity.wheel", "wheel.heave.velocity_mps");
    check(
        "bodies.heave.acceleration.wheel",
        "wheel.heave.acceleration_mps2",
    );
    check("suspension.travel.air", "spring.air.travel_m");
    check("suspension.force.air_spring", "spring.air.force_n");
    check(
        "suspension.force.suspension_damper",
        "damper.suspension.force_n",
    );
    check(
        "suspension.damper_velocity.suspension",
        "damper.suspension.velocity_mps",
    );
    check(
        "energy.power.suspension_damper",
        "damper.suspension.power_w",
    );
    check(
        "energy.power.tyre_tyre_damping",
        "tyre.tyre.damping_power_w",
    );
    check("energy.ledger.kinetic", "energy.kinetic_j");
    check("energy.ledger.potential", "energy.potential_j");
    check("energy.ledger.dissipated", "energy.dissipated_j");
    check("energy.ledger.work", "energy.work_j");
    check("energy.ledger.residual", "energy.residual_j");
    check(
        "energy.ledger.suspension_damper",
        "damper.suspension.energy_j",
    );
    // Exact duplicates are not logged: this tyre does not envelope (the effective road
    // is the road) and it is the only one (its road work is the ledger's work).
    assert_eq!(col("tyre.tyre.road_effective_m"), col("tyre.tyre.road_m"));
    let fields = d.series_fields();
    assert!(
        !fields
            .iter()
            .any(|f| f.contains("effective_road") || f.contains("road_work")),
        "{fields:?}"
    );
    assert_eq!(fields.len(), 23, "{fields:?}");
    let views = d.check_views_plot_every_series();
    assert_eq!(
        views["Tyre deflection, road at wheels (m)"]
            .iter()
            .map(|(l, _)| l.as_str())
            .collect::<Vec<_>>(),
        ["tyre deflection", "tyre road"]
    );
}

/// Exact duplicates are left out, but not what only looks like one: the
/// effective road of a tyre with enveloping is logged even where it equals the road.
#[test]
fn duplicates_are_not_logged() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dup.rrd");
    let mut out = synthetic(&model(), 1_000, 1e-3, 10.0);
    out.tyres[0].road_effective_m = out.tyres[0].road_m.clone();
    out.tyres[0].road_work_j = out.energy.work_j.clone();
    write(&path, &out, &RerunOptions::default());
    let d = decode(&path);
    let fields = d.series_fields();
    assert!(fields.contains(&"tyres.vertical.tyre_road".to_string()));
    assert!(
        !fields
            .iter()
            .any(|f| f.contains("effective_road") || f.contains("road_work")),
        "{fields:?}"
    );
    d.check_views_plot_every_series();

    let mut m = model();
    m.tyres[0].envelope = Some(roadrig::model::CamParams {
        half_length_m: 0.2,
        half_height_m: 0.1,
        exponent: 2.0,
        spacing_m: 0.1,
    });
    let rec = Recorder::open(&RerunTarget::File(path.clone()), "x").unwrap();
    rec.log_run(&m, &road(), &out, &info(), &RerunOptions::default())
        .unwrap();
    rec.finish().unwrap();
    let d = decode(&path);
    assert!(
        d.series_fields()
            .contains(&"tyres.vertical.tyre_effective_road".to_string())
    );
}

/// `Connect`: streams to a gRPC proxy (here our own `Serve`); no viewer at the address fails in `open`, not a hang.
#[cfg(feature = "web")]
#[test]
fn connect_streams_to_a_proxy() {
    let server = Recorder::open(
        &RerunTarget::Serve {
            web_port: 0,
            grpc_port: 0,
        },
        "server",
    )
    .unwrap();
    let url = server.url().unwrap();
    let port = url
        .split("%3A")
        .nth(2)
        .unwrap()
        .trim_end_matches("%2Fproxy");
    let rec = Recorder::open(
        &RerunTarget::Connect(Some(format!("127.0.0.1:{port}"))),
        "client",
    )
    .unwrap();
    assert_eq!(
        rec.url().unwrap(),
        format!("rerun+http://127.0.0.1:{port}/proxy")
    );
    let out = synthetic(&model(), 20_000, 1e-3, 10.0);
    rec.log_run(&model(), &road(), &out, &info(), &RerunOptions::default())
        .unwrap();
    rec.finish().unwrap();
    server.finish().unwrap();

    let closed = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let t0 = Instant::now();
    let e = Recorder::open(
        &RerunTarget::Connect(Some(format!("rerun+http://127.0.0.1:{closed}/proxy"))),
        "nobody",
    )
    .unwrap_err();
    assert!(format!("{e}").contains("no Rerun viewer listening"), "{e}");
    assert!(t0.elapsed() < Duration::from_secs(60));
}

/// Rerun's `RERUN=off` switch would leave an empty recording: a run asked
/// for one fails before simulating, saying why, and writes nothing.
#[test]
fn rerun_switched_off_in_the_environment_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("off.rrd");
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/car-quarter.toml");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .env("RERUN", "off")
        .args([
            "run",
            preset.to_str().unwrap(),
            "--rrd",
            path.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("RERUN=\"off\" turns Rerun logging off"),
        "{stderr}"
    );
    assert!(!path.exists(), "a file was written");
}

/// Samples of one run of the car quarter preset (the graduation DOE's).
fn car_quarter_samples() -> usize {
    let car = roadrig::preset::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/car-quarter.toml"),
        &Default::default(),
    )
    .unwrap();
    car.settings.steps() / car.settings.every() + 1
}

#[test]
fn study_writes_one_recording_per_simulation() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("doe.rrd");
    let study = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/graduation-doe.toml");
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .args([
            "study",
            study.to_str().unwrap(),
            "-q",
            "--rrd",
            path.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(st.status.success());
    // `-q` as in `run`: nothing said of the recording either.
    assert!(
        !String::from_utf8_lossy(&st.stderr).contains("recording:"),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let d = decode(&path);
    // 8 design points, each one run (its response window, 9–10 s, comes
    // from the same simulation); the desirability optimum is one of them
    // (a corner), so its check is that point's run, not a ninth.
    assert_eq!(d.recordings.len(), 8, "{:?}", d.names);
    // Logged from two threads at once, every run is whole: all its samples.
    let samples = car_quarter_samples();
    let rows: usize = d.series_chunks().iter().map(|c| c.num_rows()).sum();
    assert_eq!(rows, 8 * samples);
    // Named by what each run is for: the design point's number and its
    // factors' values; all names differ, and no run is the optimum's
    // check (it is design point 2's).
    assert!(
        d.names
            .iter()
            .any(|n| n.contains("[#0 k_s = 16000, c_s = 1000, k_t = 150000]")),
        "{:?}",
        d.names
    );
    assert_eq!(
        d.names
            .iter()
            .filter(|n| n.contains("[optimum check k_s = "))
            .count(),
        0,
        "{:?}",
        d.names
    );
    let distinct: std::collections::HashSet<&String> = d.names.iter().collect();
    assert_eq!(distinct.len(), 8, "{:?}", d.names);
    // Each run's `/run/info` lists its point's settings as `--set`s, as a
    // single run's lists its overrides: design point 0 is every factor low.
    let comp = TextDocument::descriptor_text().component;
    let infos: Vec<String> = d.chunks["/run/info"]
        .iter()
        .flat_map(|c| {
            c.iter_slices::<String>(comp)
                .flatten()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
        })
        .collect();
    assert_eq!(infos.len(), 8);
    let point0 = infos
        .iter()
        .find(|i| i.contains("[#0 k_s = 16000, c_s = 1000, k_t = 150000]"))
        .expect("design point 0's info");
    for given in [
        "## Overrides",
        "- `--set vehicle.springs.suspension.stiffness_npm=16000.0`",
        "- `--set vehicle.dampers.suspension.coefficient_nspm=1000.0`",
        "- `--set vehicle.tyres.tyre.stiffness_npm=150000.0`",
        // The response window's run (9–10 s) is part of the point's run.
        "- `--set run.windows_s=[[9.0, 10.0]]`",
    ] {
        assert!(point0.contains(given), "{given} in {point0}");
    }
    for info in &infos {
        assert_eq!(info.matches("- `--set ").count(), 4, "{info}");
    }
}

/// A study's recording takes `run`'s recording options: every 10th
/// sample (and the last) of each run with `--decimate 10`.
#[test]
fn a_study_recording_can_be_decimated() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("doe.rrd");
    let study = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/graduation-doe.toml");
    let roadrig = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
            .args(["study", study.to_str().unwrap(), "-q"])
            .args(extra)
            .output()
            .unwrap()
    };
    let out = roadrig(&["--rrd", path.to_str().unwrap(), "--decimate", "10"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let samples = car_quarter_samples();
    let kept = (samples - 1) / 10 + 1 + usize::from(!(samples - 1).is_multiple_of(10));
    let d = decode(&path);
    let rows: usize = d.series_chunks().iter().map(|c| c.num_rows()).sum();
    assert_eq!(rows, 8 * kept);
    // Without a recording the option would do nothing: refused.
    let out = roadrig(&["--decimate", "10"]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("--decimate only changes a recording: add --rrd FILE"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn default_f32_recording_holds_the_f64_values_rounded_and_is_smaller() {
    let dir = tempfile::tempdir().unwrap();
    let preset = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/presets/bus-electric-rear.toml"
    );
    let write = |name: &str, f64: bool| {
        let rrd = dir.path().join(name);
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"));
        cmd.args(["run", preset, "--duration", "5", "-q", "--rrd"])
            .arg(&rrd)
            .env("HOME", dir.path());
        if f64 {
            cmd.arg("--rrd-f64");
        }
        assert!(cmd.status().unwrap().success());
        rrd
    };
    let (full, small) = (write("f64.rrd", true), write("f32.rrd", false));
    let (a, b) = (decode(&full), decode(&small));
    assert_eq!(a.series_fields(), b.series_fields());
    for field in a.series_fields() {
        let (x, y) = (a.series(&field), b.series(&field));
        assert_eq!(x.len(), y.len(), "{field}");
        for ((tx, vx), (ty, vy)) in x.iter().zip(&y) {
            assert_eq!(tx, ty);
            // Each value is the 64-bit one rounded to the nearest f32.
            assert_eq!(*vy, *vx as f32 as f64, "{field}");
        }
    }
    let size = |p: &std::path::Path| std::fs::metadata(p).unwrap().len() as f64;
    assert!(
        size(&small) < 0.75 * size(&full),
        "{} vs {} bytes",
        size(&small),
        size(&full)
    );
}

/// A command refused for its options leaves an existing recording as it
/// was (opening one truncates it), and a finished run says where it wrote.
#[test]
fn refused_options_leave_an_existing_recording_whole() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("kept.rrd");
    let preset = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/presets/truck-quarter-cabin.toml"
    );
    let run = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
            .args(["run", preset, "--duration", "1", "--rrd"])
            .arg(&rrd)
            .args(extra)
            .env("HOME", dir.path())
            .output()
            .unwrap()
    };
    let out = run(&[]);
    assert!(out.status.success());
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        said.contains(&format!("recording: {}", rrd.display())),
        "{said}"
    );
    let before = std::fs::read(&rrd).unwrap();
    for bad in [
        &["--decimate", "0"][..],
        &["--scene-fps", "0"],
        &["--energy-bands=5,2"],
    ] {
        let out = run(bad);
        assert!(!out.status.success(), "{bad:?} is refused");
        assert_eq!(
            std::fs::read(&rrd).unwrap(),
            before,
            "{bad:?} left it whole"
        );
    }
}

#[test]
fn ctrl_c_during_a_run_writes_what_was_simulated() {
    let dir = tempfile::tempdir().unwrap();
    let (rrd, csv) = (dir.path().join("truck.rrd"), dir.path().join("truck.csv"));
    let preset = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/truck-full.toml");
    // 4e7 steps (many seconds), a sample a second.
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .args([
            "run",
            preset,
            "--duration",
            "40000",
            "--set",
            "run.output_every=1000",
            "-q",
            "--rrd",
        ])
        .arg(&rrd)
        .arg("--csv")
        .arg(&csv)
        .env("HOME", dir.path())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: signalling the child process started above.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGINT) }, 0);
    let t0 = Instant::now();
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(t0.elapsed() < Duration::from_secs(30), "stopped at once");
    let t_stop: f64 = stderr
        .split("interrupted (Ctrl-C) at t = ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no stop time in {stderr:?}"));
    assert!(t_stop > 0.0 && t_stop < 40000.0, "{stderr}");
    assert!(
        stderr.contains("the partial run is in the recording"),
        "{stderr}"
    );
    // The CSV ends at the last whole sample before the stop.
    let text = std::fs::read_to_string(&csv).unwrap();
    let last_t: f64 = text
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        last_t <= t_stop + 1e-9 && t_stop - last_t <= 1.0 + 1e-9,
        "{last_t} {t_stop}"
    );
    // The recording is whole, and says that it was interrupted.
    assert!(!dir.path().join("truck.rrd.partial").exists());
    let d = decode(&rrd);
    assert!(
        d.names
            .iter()
            .any(|n| n.starts_with("truck-full (interrupted)")),
        "{:?}",
        d.names
    );
    assert!(d.manifests >= 1, "footer written");
}

/// A symbolic link is followed: the file it names gets the recording (its
/// partial beside that file), and the link stays a link.
#[test]
fn a_link_is_followed_and_stays_a_link() {
    let dir = tempfile::tempdir().unwrap();
    let real = dir.path().join("real");
    std::fs::create_dir(&real).unwrap();
    let target = real.join("target.rrd");
    std::fs::write(&target, "earlier").unwrap();
    let link = dir.path().join("link.rrd");
    std::os::unix::fs::symlink("real/target.rrd", &link).unwrap();
    // A link to a link, and one to a file that does not exist yet.
    let chain = dir.path().join("chain.rrd");
    std::os::unix::fs::symlink("link.rrd", &chain).unwrap();
    let dangling = dir.path().join("dangling.rrd");
    std::os::unix::fs::symlink(real.join("new.rrd"), &dangling).unwrap();
    let out = synthetic(&model(), 1_000, 1e-3, 10.0);
    for (path, file) in [
        (&link, &target),
        (&chain, &target),
        (&dangling, &real.join("new.rrd")),
    ] {
        let rec = Recorder::open(&RerunTarget::File(path.clone()), "x").unwrap();
        rec.log_run(&model(), &road(), &out, &info(), &RerunOptions::default())
            .unwrap();
        let partial = real.join(format!(
            "{}.partial",
            file.file_name().unwrap().to_str().unwrap()
        ));
        assert!(partial.exists(), "written beside the file the link names");
        rec.finish().unwrap();
        assert!(!partial.exists());
        assert!(
            std::fs::symlink_metadata(path)
                .unwrap()
                .file_type()
                .is_symlink(),
            "{} is still a link",
            path.display()
        );
        assert!(std::fs::symlink_metadata(file).unwrap().is_file());
        assert_eq!(decode(path).rows(SERIES), 1_000, "{}", path.display());
    }
    let names: BTreeSet<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    assert_eq!(
        names,
        BTreeSet::from(["chain.rrd", "dangling.rrd", "link.rrd", "real"].map(String::from)),
        "nothing left beside the links"
    );
}

fn mkfifo(path: &Path) {
    let st = std::process::Command::new("mkfifo")
        .arg(path)
        .status()
        .unwrap();
    assert!(st.success());
}

/// A FIFO (or a folder, or a device) is not replaced by the recording: it
/// is refused at once, before the run, and stays what it was; nothing
/// waits for a reader.
#[test]
fn a_path_that_is_not_a_regular_file_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe.rrd");
    mkfifo(&fifo);
    let e = Recorder::open(&RerunTarget::File(fifo.clone()), "x").unwrap_err();
    assert!(format!("{e:#}").contains("FIFO"), "{e:#}");
    // A link to it is refused too.
    let link = dir.path().join("link.rrd");
    std::os::unix::fs::symlink("pipe.rrd", &link).unwrap();
    let e = Recorder::open(&RerunTarget::File(link.clone()), "x").unwrap_err();
    assert!(format!("{e:#}").contains("not a regular file"), "{e:#}");
    let e = Recorder::open(&RerunTarget::File(dir.path().to_path_buf()), "x").unwrap_err();
    assert!(format!("{e:#}").contains("a directory"), "{e:#}");

    let preset = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/car-quarter.toml");
    let study = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/graduation-doe.toml");
    for args in [
        vec!["run", preset, "--duration", "1", "-q", "--rrd"],
        vec!["study", study, "-q", "--rrd"],
    ] {
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
            .args(&args)
            .arg(&fifo)
            .env("HOME", dir.path())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let t0 = Instant::now();
        while child.try_wait().unwrap().is_none() {
            if t0.elapsed() > Duration::from_secs(120) {
                child.kill().unwrap();
                panic!("{args:?}: still running (waiting for the FIFO's reader?)");
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?}");
        assert!(
            stderr.contains("is a FIFO (named pipe), not a regular file"),
            "{args:?}: {stderr}"
        );
        assert!(
            std::fs::symlink_metadata(&fifo)
                .unwrap()
                .file_type()
                .is_fifo(),
            "{args:?}: the FIFO is still a FIFO"
        );
        assert!(!dir.path().join("pipe.rrd.partial").exists());
    }
}

/// `run --rrd -` (and `study --rrd -`) writes the recording to standard
/// output, and nothing else goes there; `--json -` with it is refused.
#[test]
fn rrd_dash_writes_the_recording_to_stdout() {
    let dir = tempfile::tempdir().unwrap();
    let preset = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/car-quarter.toml");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .args(["run", preset, "--duration", "1", "--rrd", "-"])
        .current_dir(dir.path())
        .env("HOME", dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.stdout.starts_with(b"RRF2"),
        "a recording, nothing before it"
    );
    let file = dir.path().join("stdout.rrd");
    std::fs::write(&file, &out.stdout).unwrap();
    let d = decode(&file);
    assert_eq!(d.recordings.len(), 1);
    assert!(d.manifests >= 1, "footer written");
    assert_eq!(d.rows(SERIES), 1_001);
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["stdout.rrd"], "no file named `-`");
    let study = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/graduation-doe.toml");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .args(["study", study, "--rrd", "-"])
        .current_dir(dir.path())
        .env("HOME", dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.stdout.starts_with(b"RRF2"), "the recording, no tables");
    std::fs::write(&file, &out.stdout).unwrap();
    assert!(decode(&file).recordings.len() > 1, "a recording per run");
    for args in [
        vec![
            "run",
            preset,
            "--duration",
            "1",
            "--rrd",
            "-",
            "--json",
            "-",
        ],
        vec!["study", study, "--rrd", "-", "--json", "-"],
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
            .args(&args)
            .current_dir(dir.path())
            .env("HOME", dir.path())
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?}");
        assert!(out.stdout.is_empty(), "{args:?}");
    }
}

/// A run's recording is named by its overrides, as a study's are, and
/// `/run/info` lists them all, as given; a road file of the current
/// directory is shown by the path given there, never by the machine's
/// absolute path.
#[test]
fn a_run_is_named_by_its_overrides_and_shares_no_absolute_path() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("hump.rrd");
    let repo = env!("CARGO_MANIFEST_DIR");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .args([
            "run",
            "presets/car-quarter.toml",
            "--set",
            "vehicle.dampers.suspension.coefficient_nspm=3000",
            "--road",
            "file:path=assets/roads/round-top-hump-75mm.tsv",
            "--speed",
            "40km/h",
            "--duration",
            "1",
            "-q",
            "--rrd",
        ])
        .arg(&rrd)
        .current_dir(repo)
        .env("HOME", dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let d = decode(&rrd);
    assert_eq!(
        d.names,
        [
            "car-quarter [dampers.suspension.coefficient_nspm = 3000, duration_s = 1], profile assets/roads/round-top-hump-75mm.tsv, 40 km/h"
        ]
    );
    let info = d.text("/run/info");
    for given in [
        "- `--set vehicle.dampers.suspension.coefficient_nspm=3000`",
        "- `--road file:path=assets/roads/round-top-hump-75mm.tsv`",
        "- `--speed 40km/h`",
        "- `--duration 1`",
    ] {
        assert!(info.contains(given), "{given} in {info}");
    }
    let parameters = d.text("/run/parameters");
    assert!(
        parameters.contains("path = \"assets/roads/round-top-hump-75mm.tsv\""),
        "{parameters}"
    );
    for (what, text) in [
        ("name", d.names.join("\n")),
        ("/run/info", info),
        ("/run/parameters", parameters),
        ("/run/metrics", d.text("/run/metrics")),
    ] {
        assert!(!text.contains(repo), "{what} holds {repo}: {text}");
    }
    // The metric values are by their names, without a doubled `metrics`.
    let have: BTreeSet<&str> = d.chunks.keys().map(|s| s.as_str()).collect();
    for e in [
        "/metrics/tyres/tyre/dlc",
        "/metrics/comfort/sprung/weighted_rms_mps2",
        "/metrics/damage/tyres/tyre/dlc",
        "/metrics/energy_ledger/dissipated_j",
        "/metrics/energy/dissipated_j",
    ] {
        assert!(have.contains(e), "{e} in {have:?}");
    }
    assert!(!have.iter().any(|e| e.starts_with("/metrics/metrics")));
}

/// The truck's full car with element names of spaces and punctuation,
/// two of which clean to the same part.
fn oddly_named_truck(dir: &Path) -> std::path::PathBuf {
    let mut text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/presets/truck-full.toml"
    ))
    .unwrap();
    for (old, new) in [
        ("front_left", "Front Left"),
        ("front_right", "front left"),
        ("rear_left", "rear (L)"),
        ("rear_right", "rear.right"),
    ] {
        for (from, to) in [
            (format!(".{old}_wheel]"), format!(".\"{new} wheel\"]")),
            (format!(".{old}]"), format!(".\"{new}\"]")),
            (format!("\"{old}_wheel\""), format!("\"{new} wheel\"")),
        ] {
            assert!(text.contains(&from), "{from}");
            text = text.replace(&from, &to);
        }
    }
    text = text
        .replace("axle = \"front\"", "axle = \"Front axle\"")
        .replace("axle = \"rear\"", "axle = \"rear/drive\"");
    let path = dir.join("odd.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// The name logged at an entity (`roadrig:name`), if any.
fn name_at(d: &Decoded, path: &str) -> Option<String> {
    let comp = ComponentIdentifier::try_new("roadrig:name").unwrap();
    d.chunks.get(path)?.iter().find_map(|c| {
        c.iter_slices::<String>(comp)
            .flatten()
            .map(|s| s.to_string())
            .next()
    })
}

/// Element names with spaces and punctuation become entity-path parts that
/// need no escapes (lower-case, `_` between words; names that clean to the
/// same part get `_2`, in model order); each element's entity keeps its
/// name as given. The damage of each axle and the aggregate force of each
/// wheel path are named by the axle and the path.
#[test]
fn element_names_become_clean_entity_paths() {
    let dir = tempfile::tempdir().unwrap();
    let preset = oddly_named_truck(dir.path());
    let rrd = dir.path().join("odd.rrd");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .arg("run")
        .arg(&preset)
        .args(["--duration", "0.5", "-q", "--rrd"])
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let d = decode(&rrd);
    let have: BTreeSet<&str> = d.chunks.keys().map(|s| s.as_str()).collect();
    let escaped: Vec<&&str> = have.iter().filter(|p| p.contains('\\')).collect();
    assert!(escaped.is_empty(), "escaped parts: {escaped:?}");
    for e in [
        "/tyres/static_load/front_left",
        "/tyres/static_load/front_left_2",
        "/tyres/static_load/rear_l",
        "/tyres/static_load/rear.right",
        "/scene/vehicle/wheels/front_left_2",
        "/scene/vehicle/bodies/front_left_wheel",
        "/scene/vehicle/bodies/front_left_wheel_2",
        "/scene/vehicle/bodies/rear_l_wheel",
        "/metrics/tyres/front_left_2/dlc",
        "/metrics/dampers/rear_l/energy_j",
        "/metrics/bodies/rear.right_wheel/rms_accel_mps2",
        "/metrics/damage/tyres/front_left/dlc",
        "/metrics/damage/axles/front_axle/esal",
        "/metrics/damage/axles/rear_drive/esal",
        "/metrics/damage/aggregate_force/left/p95_ratio",
        "/metrics/damage/aggregate_force/right/p95_ratio",
        "/metrics/energy/items/front_left_damping_2/energy_j",
        "/metrics/comfort/seat_body_at_x_2.37_m_y_0.6_m/weighted_rms_mps2",
    ] {
        assert!(have.contains(e), "missing {e}; have {have:?}");
    }
    assert!(
        !have
            .iter()
            .any(|p| p.starts_with("/metrics/damage/axles/0")),
        "{have:?}"
    );
    for (path, name) in [
        ("/tyres/static_load/front_left", "Front Left"),
        ("/tyres/static_load/front_left_2", "front left"),
        ("/scene/vehicle/wheels/rear_l", "rear (L)"),
        (
            "/scene/vehicle/bodies/front_left_wheel_2",
            "front left wheel",
        ),
        ("/metrics/damage/axles/rear_drive", "rear/drive"),
        (
            "/metrics/comfort/seat_body_at_x_2.37_m_y_0.6_m",
            "seat (body at x = 2.37 m, y = 0.6 m)",
        ),
    ] {
        assert_eq!(name_at(&d, path).as_deref(), Some(name), "{path}");
    }
    // Where the part is the name, the path says it all.
    for path in [
        "/metrics/tyres/rear.right",
        "/metrics/damage/aggregate_force/left",
    ] {
        assert_eq!(name_at(&d, path), None, "{path}");
    }
    // The numbers are those of the run's JSON, by name.
    let json = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .arg("run")
        .arg(&preset)
        .args(["--duration", "0.5", "--json", "-"])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    let esal = v["metrics"]["damage"]["axles"][1]["esal"].as_f64().unwrap();
    assert_eq!(v["metrics"]["damage"]["axles"][1]["axle"], "rear/drive");
    assert_eq!(
        d.scalars("/metrics/damage/axles/rear_drive/esal")[0].1,
        vec![esal]
    );
}

/// `run --energy-bands` puts its sweep in the recording as in the JSON
/// (`/metrics/energy_bands/…`) and the text (`/run/metrics`).
#[test]
fn a_recording_holds_the_energy_band_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let (rrd, json) = (dir.path().join("b.rrd"), dir.path().join("b.json"));
    let preset = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/car-quarter.toml");
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .args([
            "run",
            preset,
            "--duration",
            "2",
            "--energy-bands",
            "2,8",
            "-q",
        ])
        .arg("--rrd")
        .arg(&rrd)
        .arg("--json")
        .arg(&json)
        .env("HOME", dir.path())
        .status()
        .unwrap();
    assert!(st.success());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let bands = v["metrics"]["energy_bands"].as_array().unwrap();
    assert_eq!(bands.len(), 3);
    let d = decode(&rrd);
    for (i, b) in bands.iter().enumerate() {
        let got = d.scalars(&format!("/metrics/energy_bands/{i}/energy_j"));
        assert_eq!(got.len(), 1);
        let want = b["energy_j"].as_f64().unwrap();
        assert!(
            (got[0].1[0] - want).abs() <= 1e-12 * want.abs().max(1.0),
            "{i}"
        );
    }
    let text = d.text("/run/metrics");
    assert!(
        text.contains("dissipated energy by road frequency (low-pass sweep)"),
        "{text}"
    );
}
