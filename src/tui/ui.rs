//! Drawing: a pure function of `&App`.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style, Stylize};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{
    Axis, Block, Borders, Cell, Chart, Clear, Dataset, GraphType, LegendPosition, List, ListItem,
    Paragraph, Row, Table, Wrap,
};

use crate::road::spec::RoadSpec;

use super::app::{App, Mode, Problem, View, file_name};
use super::keys::BINDINGS;
use super::params;
use super::worker::Finished;

const PALETTE: [Color; 6] = [
    Color::Cyan,
    Color::Yellow,
    Color::Magenta,
    Color::Green,
    Color::LightBlue,
    Color::LightRed,
];
/// The previous run's curves: faint, for comparison.
const PREVIOUS: Style = Style::new().fg(Color::DarkGray).add_modifier(Modifier::DIM);

pub fn draw(app: &App, frame: &mut Frame) {
    let area = frame.area();
    let [title, body, status, help] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Fill(1),
        Constraint::Length(1),
        Constraint::Length(1),
    ])
    .areas(area);
    draw_title(app, frame, title);
    let left_width = if area.width >= 110 { 40 } else { 32 };
    let [left, right] =
        Layout::horizontal([Constraint::Length(left_width), Constraint::Fill(1)]).areas(body);
    let road_height = 7;
    let [params_area, road_area] =
        Layout::vertical([Constraint::Fill(1), Constraint::Length(road_height)]).areas(left);
    draw_params(app, frame, params_area);
    draw_road(app, frame, road_area);
    let bottom_height = if app.problems.is_empty() {
        if body.height >= 30 { 9 } else { 7 }
    } else {
        (app.problems.len() as u16 + 2).clamp(4, body.height / 2)
    };
    let [main, bottom] =
        Layout::vertical([Constraint::Fill(1), Constraint::Length(bottom_height)]).areas(right);
    match app.view {
        View::Time => draw_time(app, frame, main),
        View::Frequency => draw_frequency(app, frame, main),
        View::Modes => draw_modes(app, frame, main),
    }
    if app.problems.is_empty() {
        draw_metrics(app, frame, bottom);
    } else {
        draw_problems(app, frame, bottom);
    }
    draw_status(app, frame, status);
    draw_help_bar(frame, help);
    match &app.mode {
        Mode::Help => draw_help_overlay(frame, area),
        Mode::Presets { items, selected } => draw_presets(frame, area, items, *selected),
        Mode::ConfirmOverwrite => draw_confirm(app, frame, area),
        Mode::Normal | Mode::Editing(_) => {}
    }
}

fn draw_title(app: &App, frame: &mut Frame, area: Rect) {
    let name = app
        .current
        .as_ref()
        .map(|c| c.preset.name.clone())
        .unwrap_or_else(|| file_name(&app.path));
    let tab = |label: &str, on: bool| {
        if on {
            Span::from(format!(" {label} ")).black().on_cyan()
        } else {
            Span::from(format!(" {label} ")).dark_gray()
        }
    };
    let mut spans = vec![
        Span::from(" roadrig ").bold().black().on_white(),
        Span::from(format!(" {name} ")).bold(),
        Span::from(format!("({})  ", file_name(&app.path))).dark_gray(),
    ];
    spans.push(tab("Time", app.view == View::Time));
    spans.push(tab("Frequency", app.view == View::Frequency));
    spans.push(tab("Modes", app.view == View::Modes));
    if !app.edits.is_empty() {
        spans.push(Span::from(format!("  {} edit(s)", app.edits.len())).yellow());
    }
    frame.render_widget(Line::from(spans), area);
}

fn draw_params(app: &App, frame: &mut Frame, area: Rect) {
    let block = Block::bordered().title(" Parameters ");
    let inner = block.inner(area);
    frame.render_widget(block, area);
    // Rows: group headers and parameters; remember which row each parameter is on.
    let mut rows: Vec<Line> = Vec::new();
    let mut selected_row = 0;
    let mut group = "";
    let width = inner.width as usize;
    for (i, p) in app.params.iter().enumerate() {
        if p.group != group {
            group = &p.group;
            rows.push(Line::from(
                Span::from(
                    p.group
                        .strip_prefix("vehicle.")
                        .unwrap_or(&p.group)
                        .to_string(),
                )
                .bold()
                .blue(),
            ));
        }
        let edited = app.edits.contains_key(&p.key);
        let value = match (&app.mode, i == app.selected) {
            (Mode::Editing(buf), true) => format!("{buf}▏"),
            _ => params::display_value(app.value_of(p)),
        };
        let unit_w = 6;
        let value_w = 9;
        let leaf_w = width.saturating_sub(3 + value_w + 1 + unit_w);
        let mut leaf = p.leaf.clone();
        if leaf.chars().count() > leaf_w {
            leaf = leaf
                .chars()
                .take(leaf_w.saturating_sub(1))
                .collect::<String>()
                + "…";
        }
        let marker = if edited { "*" } else { " " };
        let text = format!(
            " {marker}{leaf:<leaf_w$}{value:>value_w$} {:<unit_w$}",
            p.unit
        );
        let mut style = Style::new();
        if edited {
            style = style.yellow();
        }
        if i == app.selected {
            style = style.add_modifier(Modifier::REVERSED);
        }
        selected_row = if i == app.selected {
            rows.len()
        } else {
            selected_row
        };
        rows.push(Line::from(Span::styled(text, style)));
    }
    let height = inner.height as usize;
    let offset = if selected_row >= height {
        selected_row + 1 - height
    } else {
        0
    };
    let visible: Vec<Line> = rows.into_iter().skip(offset).take(height).collect();
    frame.render_widget(Paragraph::new(visible), inner);
}

fn road_kind(spec: &RoadSpec) -> String {
    match spec {
        RoadSpec::Flat => "flat".into(),
        RoadSpec::Sine {
            amplitude_m,
            wavelength_m,
            frequency_hz,
            ..
        } => match (wavelength_m, frequency_hz) {
            (Some(w), _) => format!("sine, A {amplitude_m} m, λ {w} m"),
            (_, Some(f)) => format!("sine, A {amplitude_m} m, {f} Hz"),
            _ => "sine".into(),
        },
        RoadSpec::Step { height_m, at_m, .. } => format!("step {height_m} m at {at_m} m"),
        RoadSpec::Iso(iso) => match iso.class {
            Some(c) => format!("iso, class {c}, seed {}", iso.seed),
            None => format!("iso, Gd {:.2e}, seed {}", iso.roughness.gd_n0_m3, iso.seed),
        },
        RoadSpec::Shape { .. } => "shape".into(),
        RoadSpec::File(f) => format!("file {}", file_name(&f.path)),
        RoadSpec::Concat { segments, .. } => format!("concat, {} segments", segments.len()),
        RoadSpec::Repeat { spec, count } => format!("{count} × {}", road_kind(spec)),
        RoadSpec::TwoTrack { spec, .. } => format!("{}, two tracks", road_kind(spec)),
    }
}

fn draw_road(app: &App, frame: &mut Frame, area: Rect) {
    let block = Block::bordered().title(" Road & run ");
    let lines: Vec<Line> = match app.current.as_ref() {
        Some(fin) => {
            let s = &fin.preset.settings;
            let envelope = fin.preset.model.tyres.iter().any(|t| t.envelope.is_some());
            vec![
                Line::from(format!("kind   {}", road_kind(&fin.preset.road))),
                Line::from(format!(
                    "speed  {} m/s ({:.0} km/h)",
                    params::display_value(s.speed_mps),
                    s.speed_mps * 3.6
                )),
                Line::from(format!(
                    "length {:.0} m in {} s",
                    s.speed_mps * s.duration_s,
                    params::display_value(s.duration_s)
                )),
                Line::from(format!(
                    "step   dt {} ms, {}",
                    params::display_value(s.dt_s * 1e3),
                    s.integrator.name()
                )),
                Line::from(format!(
                    "tyre enveloping {}",
                    if envelope { "on" } else { "off" }
                )),
            ]
        }
        None => vec![Line::from("running…")],
    };
    frame.render_widget(Paragraph::new(lines).block(block), area);
}

/// Min and max per bucket, in the order they occur, so a curve keeps its
/// peaks when 60 000 samples go into 100 columns.
pub fn downsample(x: &[f64], y: &[f64], buckets: usize) -> Vec<(f64, f64)> {
    let n = x.len().min(y.len());
    if n == 0 || buckets == 0 {
        return Vec::new();
    }
    if n <= buckets * 2 {
        return x.iter().zip(y).map(|(a, b)| (*a, *b)).collect();
    }
    let mut out = Vec::with_capacity(buckets * 2);
    for b in 0..buckets {
        let (lo, hi) = (
            b * n / buckets,
            ((b + 1) * n / buckets).max(b * n / buckets + 1),
        );
        let (mut imin, mut imax) = (lo, lo);
        for i in lo..hi {
            if y[i] < y[imin] {
                imin = i;
            }
            if y[i] > y[imax] {
                imax = i;
            }
        }
        let (first, second) = if imin <= imax {
            (imin, imax)
        } else {
            (imax, imin)
        };
        out.push((x[first], y[first]));
        if second != first {
            out.push((x[second], y[second]));
        }
    }
    out
}

/// One curve: name, points, and whether it belongs to the previous run.
struct Curve {
    name: String,
    points: Vec<(f64, f64)>,
    previous: bool,
}

struct Plot<'a> {
    title: &'a str,
    unit: &'a str,
    curves: Vec<Curve>,
    x_bounds: [f64; 2],
    x_labels: Vec<String>,
    /// Axis values are log10 of the quantity (labels show 10^v).
    y_log: bool,
}

fn draw_plot(frame: &mut Frame, area: Rect, plot: Plot) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for c in &plot.curves {
        for &(_, y) in &c.points {
            if y.is_finite() {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        (lo, hi) = (lo - 0.5, hi + 0.5);
    }
    let pad = 0.05 * (hi - lo);
    // Gains and PSDs are never negative: do not pad below zero.
    let (lo, hi) = (
        if lo >= 0.0 && !plot.y_log {
            (lo - pad).max(0.0)
        } else {
            lo - pad
        },
        hi + pad,
    );
    let label = |v: f64| {
        if plot.y_log {
            format!("{:.0e}", 10f64.powf(v))
        } else {
            short(v)
        }
    };
    let y_labels = vec![label(lo), label(0.5 * (lo + hi)), label(hi)];
    let mut datasets = Vec::new();
    // Previous run first so the current curves draw over it.
    let mut color = 0;
    for c in plot.curves.iter().filter(|c| c.previous) {
        datasets.push(
            Dataset::default()
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(PREVIOUS)
                .data(&c.points),
        );
    }
    for c in plot.curves.iter().filter(|c| !c.previous) {
        datasets.push(
            Dataset::default()
                .name(c.name.clone())
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(Style::new().fg(PALETTE[color % PALETTE.len()]))
                .data(&c.points),
        );
        color += 1;
    }
    let title = if plot.unit.is_empty() {
        format!(" {} ", plot.title)
    } else {
        format!(" {} [{}] ", plot.title, plot.unit)
    };
    let chart = Chart::new(datasets)
        .block(Block::bordered().title(title))
        .x_axis(
            Axis::default()
                .bounds(plot.x_bounds)
                .labels(plot.x_labels)
                .style(Style::new().dark_gray()),
        )
        .y_axis(
            Axis::default()
                .bounds([lo, hi])
                .labels(y_labels)
                .style(Style::new().dark_gray()),
        )
        .legend_position(Some(LegendPosition::TopRight));
    frame.render_widget(chart, area);
}

fn short(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else if a >= 0.1 {
        format!("{v:.2}")
    } else {
        format!("{v:.1e}")
    }
}

/// Series of one run for the time view, scaled for display.
fn time_series(fin: &Finished, which: usize) -> Vec<(String, Vec<f64>)> {
    let out = &fin.result.output;
    let model = &fin.result.sim.model;
    match which {
        0 => out
            .tyres
            .iter()
            .map(|t| (t.name.clone(), t.force_n.iter().map(|f| f / 1e3).collect()))
            .collect(),
        1 => out
            .dofs
            .iter()
            .zip(&model.dofs)
            .filter(|(_, d)| {
                d.kind == crate::model::DofKind::Heave
                    && matches!(
                        model.bodies[d.body].role,
                        crate::model::BodyRole::Sprung | crate::model::BodyRole::Cabin
                    )
            })
            .map(|(s, d)| (model.bodies[d.body].name.clone(), s.acceleration.clone()))
            .collect(),
        2 => out
            .springs
            .iter()
            .map(|s| (s.name.clone(), s.travel_m.iter().map(|m| m * 1e3).collect()))
            .collect(),
        _ => out
            .dampers
            .iter()
            .map(|d| (d.name.clone(), d.energy_j.iter().map(|e| e / 1e3).collect()))
            .collect(),
    }
}

fn draw_time(app: &App, frame: &mut Frame, area: Rect) {
    let Some(cur) = app.current.as_ref() else {
        frame.render_widget(
            Paragraph::new("running the first simulation…").block(Block::bordered()),
            area,
        );
        return;
    };
    let [top, bottom] = Layout::vertical([Constraint::Fill(1), Constraint::Fill(1)]).areas(area);
    let [a, b] = Layout::horizontal([Constraint::Fill(1), Constraint::Fill(1)]).areas(top);
    let [c, d] = Layout::horizontal([Constraint::Fill(1), Constraint::Fill(1)]).areas(bottom);
    let specs = [
        ("Tyre force", "kN"),
        ("Body acceleration", "m/s²"),
        ("Suspension travel", "mm"),
        ("Damper energy", "kJ"),
    ];
    let t_end = cur
        .result
        .output
        .time_s
        .last()
        .copied()
        .unwrap_or(1.0)
        .max(1e-9);
    for (i, (cell, (title, unit))) in [a, b, c, d].into_iter().zip(specs).enumerate() {
        let buckets = cell.width.saturating_sub(10).max(1) as usize * 2;
        let mut curves = Vec::new();
        if let Some(prev) = app.previous.as_ref() {
            for (name, y) in time_series(prev, i) {
                curves.push(Curve {
                    name,
                    points: downsample(&prev.result.output.time_s, &y, buckets),
                    previous: true,
                });
            }
        }
        for (name, y) in time_series(cur, i) {
            curves.push(Curve {
                name,
                points: downsample(&cur.result.output.time_s, &y, buckets),
                previous: false,
            });
        }
        let x_labels = vec![
            "0".to_string(),
            short(t_end / 2.0),
            format!("{} s", short(t_end)),
        ];
        draw_plot(
            frame,
            cell,
            Plot {
                title,
                unit,
                curves,
                x_bounds: [0.0, t_end],
                x_labels,
                y_log: false,
            },
        );
    }
}

fn draw_frequency(app: &App, frame: &mut Frame, area: Rect) {
    let Some(cur) = app.current.as_ref() else {
        return;
    };
    let [top, bottom] = Layout::vertical([Constraint::Fill(1), Constraint::Fill(1)]).areas(area);
    let [a, b] = Layout::horizontal([Constraint::Fill(1), Constraint::Fill(1)]).areas(top);
    let (f_lo, f_hi) = (0.3f64.log10(), 40f64.log10());
    let x_labels = vec![
        "0.3".to_string(),
        format!("{:.1}", 10f64.powf(0.5 * (f_lo + f_hi))),
        "40 Hz".to_string(),
    ];
    let runs: Vec<(&Finished, bool)> = app
        .previous
        .iter()
        .map(|p| (p.as_ref(), true))
        .chain(std::iter::once((cur.as_ref(), false)))
        .collect();
    let curve = |runs: &[(&Finished, bool)],
                 name: &str,
                 pick: &dyn Fn(&Finished) -> (Vec<f64>, Vec<f64>),
                 log_y: bool|
     -> Vec<Curve> {
        runs.iter()
            .map(|(f, previous)| {
                let (x, y) = pick(f);
                let points = x
                    .iter()
                    .zip(&y)
                    .filter(|(_, v)| !log_y || **v > 0.0)
                    .map(|(x, v)| (x.log10(), if log_y { v.log10() } else { *v }))
                    .collect();
                Curve {
                    name: name.to_string(),
                    points,
                    previous: *previous,
                }
            })
            .collect()
    };
    let tyre = curve(
        &runs,
        "tyre",
        &|f| {
            (
                f.spectra.freq_hz.clone(),
                f.spectra.tyre_force_gain.iter().map(|g| g / 1e3).collect(),
            )
        },
        false,
    );
    draw_plot(
        frame,
        a,
        Plot {
            title: "FRF tyre force",
            unit: "kN/m",
            curves: tyre,
            x_bounds: [f_lo, f_hi],
            x_labels: x_labels.clone(),
            y_log: false,
        },
    );
    let body_name = cur.spectra.body_name.clone();
    let body = curve(
        &runs,
        &body_name,
        &|f| (f.spectra.freq_hz.clone(), f.spectra.body_accel_gain.clone()),
        false,
    );
    draw_plot(
        frame,
        b,
        Plot {
            title: "FRF body accel",
            unit: "m/s² per m",
            curves: body,
            x_bounds: [f_lo, f_hi],
            x_labels: x_labels.clone(),
            y_log: false,
        },
    );
    let psd = curve(
        &runs,
        "road",
        &|f| {
            (
                f.spectra.road_psd_freq_hz.clone(),
                f.spectra.road_psd.clone(),
            )
        },
        true,
    );
    draw_plot(
        frame,
        bottom,
        Plot {
            title: "Road PSD under the first tyre",
            unit: "m²/Hz, log",
            curves: psd,
            x_bounds: [f_lo, f_hi],
            x_labels,
            y_log: true,
        },
    );
}

fn draw_modes(app: &App, frame: &mut Frame, area: Rect) {
    let block = Block::bordered().title(" Modes (linearised at equilibrium, dampers at 0.1 m/s) ");
    let Some(cur) = app.current.as_ref() else {
        frame.render_widget(block, area);
        return;
    };
    let prev = app.previous.as_ref().map(|p| &p.modes);
    let header = Row::new([
        "#",
        "dominant DOF",
        "f [Hz]",
        "ζ [-]",
        "prev f [Hz]",
        "prev ζ [-]",
    ])
    .bold();
    let rows = cur.modes.iter().enumerate().map(|(i, m)| {
        let p = prev.and_then(|p| p.get(i));
        Row::new(vec![
            Cell::from(format!("{}", i + 1)),
            Cell::from(m.name.clone()),
            Cell::from(format!("{:.3}", m.frequency_hz)),
            Cell::from(format!("{:.3}", m.damping_ratio)),
            Cell::from(
                p.map(|p| format!("{:.3}", p.frequency_hz))
                    .unwrap_or_default(),
            )
            .dark_gray(),
            Cell::from(
                p.map(|p| format!("{:.3}", p.damping_ratio))
                    .unwrap_or_default(),
            )
            .dark_gray(),
        ])
    });
    let widths = [
        Constraint::Length(3),
        Constraint::Fill(2),
        Constraint::Length(9),
        Constraint::Length(8),
        Constraint::Length(12),
        Constraint::Length(11),
    ];
    frame.render_widget(Table::new(rows, widths).header(header).block(block), area);
}

fn draw_metrics(app: &App, frame: &mut Frame, area: Rect) {
    let block = Block::bordered().title(" Metrics ");
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let Some(cur) = app.current.as_ref() else {
        return;
    };
    let m = &cur.result.metrics;
    let s = &cur.result.summary;
    let [left, right] =
        Layout::horizontal([Constraint::Percentage(52), Constraint::Percentage(48)])
            .spacing(2)
            .areas(inner);
    let header = Row::new(["tyre", "DLC", "RMS dyn", "damage", "losses"]).bold();
    let rows: Vec<Row> = m
        .damage
        .tyres
        .iter()
        .map(|t| {
            let rms = s
                .tyres
                .iter()
                .find(|x| x.name == t.name)
                .map(|x| x.rms_dynamic_n)
                .unwrap_or(t.rms_dynamic_n);
            Row::new(vec![
                t.name.clone(),
                format!("{:.4}", t.dlc),
                format!("{:.2} kN", rms / 1e3),
                format!("{:.4}", t.damage_ratio),
                format!("{}", t.contact_losses),
            ])
        })
        .collect();
    let table_height = (rows.len() as u16 + 1).min(left.height.saturating_sub(1));
    let [tyres, totals] =
        Layout::vertical([Constraint::Length(table_height), Constraint::Fill(1)]).areas(left);
    let widths = [
        Constraint::Fill(1),
        Constraint::Length(7),
        Constraint::Length(9),
        Constraint::Length(7),
        Constraint::Length(6),
    ];
    frame.render_widget(Table::new(rows, widths).header(header), tyres);
    let totals_text = vec![
        Line::from(format!(
            "c_r damping {:.3e} · tyre {:.3e}",
            m.energy.c_r_damp, m.energy.c_r_tyre
        )),
        Line::from(format!(
            "dissipated {:.2} kJ · {:.3} kWh/km",
            m.energy.dissipated_j / 1e3,
            m.energy.kwh_per_km
        ))
        .dark_gray(),
    ];
    frame.render_widget(Paragraph::new(totals_text), totals);
    let header = Row::new(["damper", "mean power", "c_r"]).bold();
    let rows: Vec<Row> = s
        .dampers
        .iter()
        .map(|d| {
            let c_r = m
                .energy
                .items
                .iter()
                .find(|i| i.name == d.name)
                .map(|i| i.c_r)
                .unwrap_or(0.0);
            Row::new(vec![
                d.name.clone(),
                format!("{:.1} W", d.mean_power_w),
                format!("{c_r:.2e}"),
            ])
        })
        .collect();
    let table_height = (rows.len() as u16 + 1).min(right.height.saturating_sub(1));
    let [dampers, comfort] =
        Layout::vertical([Constraint::Length(table_height), Constraint::Fill(1)]).areas(right);
    let widths = [
        Constraint::Fill(1),
        Constraint::Length(11),
        Constraint::Length(9),
    ];
    frame.render_widget(Table::new(rows, widths).header(header), dampers);
    let comfort_lines: Vec<Line> = m
        .comfort
        .iter()
        .map(|c| {
            Line::from(format!(
                "{} a_w {:.3} m/s², {}",
                c.name, c.weighted_rms_mps2, c.label
            ))
        })
        .collect();
    frame.render_widget(Paragraph::new(comfort_lines), comfort);
}

fn draw_problems(app: &App, frame: &mut Frame, area: Rect) {
    let title = match app.problem_kind {
        Some(Problem::RunFailed) => " Run failed (last good result shown) ",
        _ => " Preset errors (last good model kept) ",
    };
    let block = Block::bordered()
        .title(title)
        .border_style(Style::new().red());
    let lines: Vec<Line> = app
        .problems
        .iter()
        .map(|l| Line::from(l.clone()).red())
        .collect();
    frame.render_widget(
        Paragraph::new(lines)
            .wrap(Wrap { trim: false })
            .block(block),
        area,
    );
}

fn draw_status(app: &App, frame: &mut Frame, area: Rect) {
    let timing = if !app.show_timings {
        "run [masked]".to_string()
    } else {
        match (app.current.as_ref(), app.frame_latency.or(app.latency)) {
            (Some(c), Some(l)) => format!(
                "run {:.0} ms · key→screen {:.0} ms",
                c.run_time.as_secs_f64() * 1e3,
                l.as_secs_f64() * 1e3
            ),
            (Some(c), None) => format!("run {:.0} ms", c.run_time.as_secs_f64() * 1e3),
            _ => String::new(),
        }
    };
    let state = if app.is_running() {
        Span::from(" running… ").black().on_yellow()
    } else {
        Span::from(" ready ").black().on_green()
    };
    let mut spans = vec![state, Span::from(format!(" {timing} ")).dark_gray()];
    if let Some(p) = app.selected_param() {
        let mut s = format!("│ {}", p.key);
        if app.edits.contains_key(&p.key) {
            s.push_str(&format!(" (file {})", params::display_value(p.file_value)));
        }
        spans.push(Span::from(s));
    }
    if !app.status.is_empty() {
        spans.push(Span::from(format!(" │ {}", app.status)).cyan());
    }
    if let Mode::Editing(_) = app.mode {
        spans.push(Span::from(" │ type a value, Enter to apply, Esc to cancel").yellow());
    }
    frame.render_widget(Line::from(spans), area);
}

fn draw_help_bar(frame: &mut Frame, area: Rect) {
    let mut spans = Vec::new();
    for b in BINDINGS {
        if let Some(text) = b.bar {
            spans.push(Span::from(format!(" {} ", b.label)).black().on_gray());
            spans.push(Span::from(format!("{text} ")));
        }
    }
    frame.render_widget(Line::from(spans), area);
}

fn centered(area: Rect, width: u16, height: u16) -> Rect {
    let w = width.min(area.width);
    let h = height.min(area.height);
    Rect {
        x: area.x + (area.width - w) / 2,
        y: area.y + (area.height - h) / 2,
        width: w,
        height: h,
    }
}

fn draw_help_overlay(frame: &mut Frame, area: Rect) {
    let rows = BINDINGS
        .iter()
        .map(|b| Row::new(vec![Cell::from(b.label).bold(), Cell::from(b.help)]));
    let popup = centered(area, 60, BINDINGS.len() as u16 + 5);
    frame.render_widget(Clear, popup);
    let block = Block::bordered()
        .title(" Keys (any key closes) ")
        .borders(Borders::ALL);
    let inner = block.inner(popup);
    frame.render_widget(block, popup);
    let [table, note] = Layout::vertical([Constraint::Fill(1), Constraint::Length(2)]).areas(inner);
    frame.render_widget(
        Table::new(rows, [Constraint::Length(12), Constraint::Fill(1)]),
        table,
    );
    frame.render_widget(
        Paragraph::new(
            "Edits are --set overrides on the file; the file is watched and re-run on save.",
        )
        .wrap(Wrap { trim: true })
        .dark_gray(),
        note,
    );
}

fn draw_presets(frame: &mut Frame, area: Rect, items: &[std::path::PathBuf], selected: usize) {
    let popup = centered(area, 44, items.len() as u16 + 2);
    frame.render_widget(Clear, popup);
    let list: Vec<ListItem> = items
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let item = ListItem::new(file_name(p));
            if i == selected { item.reversed() } else { item }
        })
        .collect();
    frame.render_widget(
        List::new(list).block(Block::bordered().title(" Presets (Enter opens, Esc closes) ")),
        popup,
    );
}

fn draw_confirm(app: &App, frame: &mut Frame, area: Rect) {
    let popup = centered(area, 56, 4);
    frame.render_widget(Clear, popup);
    let text = format!(
        "Write {} edit(s) into {}? (y/n)",
        app.edits.len(),
        file_name(&app.path)
    );
    frame.render_widget(
        Paragraph::new(text)
            .wrap(Wrap { trim: true })
            .block(Block::bordered().title(" Save ").yellow()),
        popup,
    );
}
