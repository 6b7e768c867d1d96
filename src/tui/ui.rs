//! Drawing: a pure function of `&App`.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style, Stylize};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{
    Axis, Block, Borders, Cell, Chart, Clear, Dataset, GraphType, LegendPosition, List, ListItem,
    ListState, Paragraph, Row, Table,
};

use crate::road::spec::RoadSpec;

use super::app::{App, Mode, Problem, View, file_name, shown_path};
use super::keys::{bar_entries, help_rows};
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
/// What the legend calls them.
const PREVIOUS_LABEL: &str = "· previous run";

pub fn draw(app: &App, frame: &mut Frame) {
    let area = frame.area();
    let status_lines = status_lines(app, area.width as usize);
    let [title, body, status, help] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Fill(1),
        Constraint::Length(status_lines.len() as u16),
        Constraint::Length(1),
    ])
    .areas(area);
    draw_title(app, frame, title);
    // Below 80 columns the charts and tables need the room more than the
    // parameters' long names; wide terminals give the Road & run panel's
    // road labels room.
    let left_width = match area.width {
        220.. => 60,
        180.. => 50,
        110.. => 40,
        80.. => 32,
        w => (w * 2 / 5).max(28),
    };
    let [left, right] =
        Layout::horizontal([Constraint::Length(left_width), Constraint::Fill(1)]).areas(body);
    let road = road_lines(app, left_width.saturating_sub(2) as usize);
    let [params_area, road_area] = Layout::vertical([
        Constraint::Fill(1),
        // Five lines without a load case, also before the first run.
        Constraint::Length(road.len().max(5) as u16 + 2),
    ])
    .areas(left);
    draw_params(app, frame, params_area);
    draw_road(frame, road_area, road);
    let inner_width = right.width.saturating_sub(2) as usize;
    let (bottom_lines, bottom_height) = if app.problems.is_empty() {
        // As high as the tables need (all tyres and dampers), within a share of the body.
        let needed = metrics_height(app, inner_width) + 2;
        let cap = (body.height * 2 / 5).max(7);
        (Vec::new(), needed.clamp(7, cap))
    } else {
        let cap = (body.height / 2).max(4);
        let lines = problem_lines(
            &app.problems,
            inner_width,
            cap.saturating_sub(2) as usize,
            "  ",
        );
        let h = (lines.len() as u16 + 2).clamp(4, cap);
        (lines, h)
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
        draw_problems(app, frame, bottom, bottom_lines);
    }
    frame.render_widget(Paragraph::new(status_lines), status);
    draw_help_bar(frame, help);
    match &app.mode {
        Mode::Help { scroll } => draw_help_overlay(app, frame, area, *scroll),
        Mode::Presets { items, selected } => {
            draw_presets(frame, area, items, *selected, &app.presets_dir)
        }
        Mode::ConfirmOverwrite => draw_confirm(frame, area, " Save ", &save_prompt(app)),
        Mode::ConfirmSwitch(path) => draw_confirm(
            frame,
            area,
            " Switch preset ",
            &[format!(
                "Drop the {} unsaved edit(s) and open {}? (y/n; to keep them, answer n and save with s)",
                app.unsaved_edits(),
                shown_path(path)
            )],
        ),
        Mode::ConfirmResetAll => draw_confirm(
            frame,
            area,
            " Reset all ",
            &[format!(
                "Reset all {} edit(s) to the values of {}? (0 or y resets; n keeps them)",
                app.edits.len(),
                shown_path(&app.path)
            )],
        ),
        Mode::ConfirmQuit => draw_confirm(
            frame,
            area,
            " Quit ",
            &[format!(
                "Quit and drop the {} unsaved edit(s)? (q or y quits; to keep them, answer n and save with s or S)",
                app.unsaved_edits()
            )],
        ),
        Mode::Normal | Mode::Editing { .. } => {}
    }
}

/// `S`'s question: every value it writes, and where, and what it does not write.
fn save_prompt(app: &App) -> Vec<String> {
    let writes = app.writes();
    let mut lines = vec![format!(
        "Write {} edit(s) into {}? (y/n)",
        writes.len(),
        shown_path(&app.path)
    )];
    lines.extend(writes.iter().map(|w| {
        // A value typed in another unit: say how it is written.
        let typed = app.typed.get(&w.key).and_then(|t| {
            let p = app.params.iter().find(|p| p.key == w.key)?;
            Some(format!(" ({t} written as {} {})", w.value, p.unit))
        });
        format!("  {}{}", w.describe(), typed.unwrap_or_default())
    }));
    if !app.fixed_set.is_empty() {
        lines.push(format!(
            "Not written (start-up overrides, for the runs only): --set {}",
            app.fixed_set.join(" ")
        ));
    }
    if let Some(case) = &app.load_case {
        lines.push(format!(
            "The file's load_case stays as it is (load case {case} is chosen for the runs only)"
        ));
    }
    lines
}

fn width_of(s: &str) -> usize {
    Span::raw(s).width()
}

/// `s` cut to `max` columns with a trailing `…`.
fn truncate(s: &str, max: usize) -> String {
    if width_of(s) <= max {
        return s.to_string();
    }
    if max == 0 {
        return String::new();
    }
    let mut out = String::new();
    for c in s.chars() {
        if width_of(&out) + width_of(c.encode_utf8(&mut [0; 4])) + 1 > max {
            break;
        }
        out.push(c);
    }
    out + "…"
}

/// `s` cut from the left to `max` columns with a leading `…` (keeps the end of a key path).
fn truncate_left(s: &str, max: usize) -> String {
    if width_of(s) <= max {
        return s.to_string();
    }
    if max == 0 {
        return String::new();
    }
    let chars: Vec<char> = s.chars().collect();
    let mut start = chars.len();
    let mut w = 1;
    while start > 0 && w < max {
        start -= 1;
        w += 1;
    }
    format!("…{}", chars[start..].iter().collect::<String>())
}

/// Word-wrap `text` to `width` columns; words longer than a line are split.
/// Continuation lines start with `indent`.
pub fn wrap(text: &str, width: usize, indent: &str) -> Vec<String> {
    let width = width.max(1);
    let mut lines = Vec::new();
    let mut line = String::new();
    let mut has_word = false;
    for word in text.split(' ') {
        let mut word = word.to_string();
        loop {
            let sep = usize::from(has_word);
            let room = width.saturating_sub(width_of(&line) + sep);
            if width_of(&word) <= room {
                if has_word {
                    line.push(' ');
                }
                line.push_str(&word);
                has_word = true;
                break;
            }
            if has_word {
                lines.push(std::mem::replace(&mut line, indent.to_string()));
                has_word = false;
                continue;
            }
            // Alone on its line and still too long: split it.
            let room = width.saturating_sub(width_of(&line)).max(1);
            line.extend(word.chars().take(room));
            word = word.chars().skip(room).collect();
            lines.push(std::mem::replace(&mut line, indent.to_string()));
        }
    }
    if has_word || lines.is_empty() {
        lines.push(line);
    }
    lines
}

/// The longest run of whole words of `text` that fits in `width`
/// columns, and the rest.
fn head_words(text: &str, width: usize) -> (&str, &str) {
    let ends = text.match_indices(' ').map(|(i, _)| i).chain([text.len()]);
    let end = ends
        .take_while(|&i| width_of(&text[..i]) <= width)
        .last()
        .unwrap_or(0);
    (&text[..end], text[end..].trim_start_matches(' '))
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
    let badge = Span::from(" roadrig ").bold().black().on_white();
    let tabs = [
        tab("Time", app.view == View::Time),
        tab("Frequency", app.view == View::Frequency),
        tab("Modes", app.view == View::Modes),
    ];
    let mut counted = Vec::new();
    if let Some(n) = app.edit_count() {
        counted.push(n);
    }
    if !app.fixed_set.is_empty() {
        counted.push(format!("--set {}", app.fixed_set.join(" ")));
    }
    let edits =
        (!counted.is_empty()).then(|| Span::from(format!("  {}", counted.join(" · "))).yellow());
    let fixed: usize = badge.width()
        + tabs.iter().map(Span::width).sum::<usize>()
        + edits.as_ref().map_or(0, Span::width);
    // The tabs and the edit count come first; the file's path (cut from
    // its left, down to its file name) only if it fits, then the name.
    let room = (area.width as usize).saturating_sub(fixed);
    let name_span = format!(" {name} ");
    let path_room = room.saturating_sub(width_of(&name_span) + 4);
    let file = shorten_path(&shown_path(&app.path), path_room)
        .map(|p| Span::from(format!("({p})  ")).dark_gray());
    let mut spans = vec![badge];
    if let Some(file) = file {
        spans.push(Span::from(name_span).bold());
        spans.push(file);
    } else {
        let n = truncate(&name_span, room.saturating_sub(2));
        spans.push(Span::from(format!("{n}  ")).bold());
    }
    spans.extend(tabs);
    spans.extend(edits);
    frame.render_widget(Line::from(spans), area);
}

/// `path` in `max` columns: whole, or cut from the left at a `/` with a
/// leading `…/` (`…/presets/bus.toml`), down to its file name; None if
/// not even that fits.
fn shorten_path(path: &str, max: usize) -> Option<String> {
    if width_of(path) <= max {
        return Some(path.to_string());
    }
    let mut rest = path;
    while let Some((_, tail)) = rest.split_once('/') {
        rest = tail;
        let short = format!("…/{rest}");
        if width_of(&short) <= max {
            return Some(short);
        }
    }
    None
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
        let (value, unit) = p.shown_parts(app.value_of(p));
        // Narrow panels: units are at most 5 wide, values 8 (display_value).
        let (value_w, unit_w) = if width < 36 { (8, 5) } else { (9, 6) };
        let leaf_w = width.saturating_sub(3 + value_w + 1 + unit_w);
        let mut leaf = p.leaf.clone();
        if width_of(&leaf) > leaf_w {
            // The unit is shown: drop the key's unit suffix (`coefficient_nspm` → `coefficient`).
            leaf = params::strip_unit_suffix(&leaf).to_string();
        }
        let marker = if edited { "*" } else { " " };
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
        if let (
            Mode::Editing {
                text,
                cursor,
                fresh,
            },
            true,
        ) = (&app.mode, i == app.selected)
        {
            rows.push(edit_row(
                EditBox {
                    text,
                    cursor: *cursor,
                    fresh: *fresh,
                },
                &format!(" {marker}{leaf}"),
                p.unit,
                (leaf_w + 2, value_w, unit_w),
                style,
            ));
            continue;
        }
        let leaf = truncate(&leaf, leaf_w);
        let text = format!(" {marker}{leaf:<leaf_w$}{value:>value_w$} {unit:<unit_w$}");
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

/// The edit box's text and cursor, as `Mode::Editing` holds them.
struct EditBox<'a> {
    text: &'a str,
    cursor: usize,
    fresh: bool,
}

/// The selected row while a value is typed: the name, the text with the
/// cursor (`▏`; selected, when typing replaces it), and the parameter's
/// unit unless the text has one of its own (`5 kN s/m`). The text takes
/// the unit's room and then the name's where it is long, and is cut from
/// the left where still longer (the cursor stays in view).
fn edit_row(
    edit: EditBox,
    head: &str,
    unit: &str,
    (head_w, value_w, unit_w): (usize, usize, usize),
    style: Style,
) -> Line<'static> {
    let chars: Vec<char> = edit.text.chars().collect();
    let cursor = edit.cursor.min(chars.len());
    let before: String = chars[..cursor].iter().collect();
    let after: String = chars[cursor..].iter().collect();
    let own_unit = params::has_typed_unit(edit.text);
    let unit_text = if own_unit {
        String::new()
    } else {
        format!(" {unit:<unit_w$}")
    };
    let total = head_w + value_w + 1 + unit_w;
    let field = |head_w: usize| total.saturating_sub(head_w + width_of(&unit_text));
    let needed = width_of(edit.text) + 1;
    // The name gives up columns to the text, down to 6 of its own.
    let head_w = match needed.checked_sub(field(head_w)) {
        Some(over) if over > 0 => head_w.saturating_sub(over).max(6.min(head_w)),
        _ => head_w,
    };
    let room = field(head_w);
    let head = truncate(head, head_w);
    let head = format!("{head:<head_w$}");
    // Cut from the left (the end and the cursor matter most).
    let mut before = before;
    while width_of(&before) + 1 + width_of(&after) > room && !before.is_empty() {
        before.remove(0);
    }
    let mut after = after;
    while width_of(&before) + 1 + width_of(&after) > room && !after.is_empty() {
        after.pop();
    }
    let pad = room.saturating_sub(width_of(&before) + 1 + width_of(&after));
    let text_style = if edit.fresh {
        Style::new().black().on_yellow()
    } else {
        style
    };
    Line::from(vec![
        Span::styled(format!("{head}{}", " ".repeat(pad)), style),
        Span::styled(before, text_style),
        Span::styled("▏", style),
        Span::styled(after, text_style),
        Span::styled(unit_text, style),
    ])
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

/// The Road & run panel's lines, for `width` columns.
fn road_lines(app: &App, width: usize) -> Vec<String> {
    let Some(fin) = app.current.as_ref() else {
        let text = if app.problems.is_empty() {
            "running…"
        } else {
            "no model yet"
        };
        return vec![text.into()];
    };
    let s = &fin.preset.settings;
    let envelope = fin.preset.model.tyres.iter().any(|t| t.envelope.is_some());
    let mut lines = vec![
        format!("kind   {}", road_kind(&fin.preset.road)),
        format!(
            "speed  {} m/s ({:.0} km/h)",
            params::display_value(s.speed_mps),
            s.speed_mps * 3.6
        ),
        format!(
            "length {:.0} m in {} s",
            s.speed_mps * s.duration_s,
            params::display_value(s.duration_s)
        ),
        format!(
            "step   dt {} ms, {}",
            params::display_value(s.dt_s * 1e3),
            s.integrator.name()
        ),
        format!("tyre enveloping {}", if envelope { "on" } else { "off" }),
    ];
    // Its values replace the file's own lines for its keys: say which one runs.
    if let Some(case) = &fin.preset.load_case {
        let of = format!("load case {case} (of {})", fin.preset.load_cases.join(", "));
        // Where it fits, how to run another one.
        let with_key = format!("{}; l: next)", of.trim_end_matches(')'));
        lines.push(
            if fin.preset.load_cases.len() > 1 && width_of(&with_key) <= width {
                with_key
            } else {
                of
            },
        );
    }
    lines
}

fn draw_road(frame: &mut Frame, area: Rect, lines: Vec<String>) {
    let width = area.width.saturating_sub(2) as usize;
    let lines: Vec<Line> = lines
        .iter()
        .map(|l| Line::from(truncate(l, width)))
        .collect();
    let block = Block::bordered().title(" Road & run ");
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
    /// For narrow charts: the unit is kept, the title shortened.
    short_title: &'a str,
    unit: &'a str,
    curves: Vec<Curve>,
    x_bounds: [f64; 2],
    x_axis: XAxis,
    /// Axis values are log10 of the quantity (labels show 10^v).
    y_log: bool,
}

/// What the x axis shows: the time in s, or the frequency in Hz on a log
/// scale (its bounds are then log10 of the frequency).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum XAxis {
    Time,
    Frequency,
}

impl XAxis {
    /// The axis title, written on the axis line, and the short one for
    /// narrow charts.
    fn titles(self) -> [&'static str; 2] {
        match self {
            XAxis::Time => ["time [s]", "t [s]"],
            XAxis::Frequency => ["frequency [Hz]", "f [Hz]"],
        }
    }

    fn unit(self) -> &'static str {
        match self {
            XAxis::Time => "s",
            XAxis::Frequency => "Hz",
        }
    }

    /// Candidate tick values inside `[lo, hi]` (the axis's own units),
    /// the densest first; the ends are labelled anyway.
    fn candidates(self, lo: f64, hi: f64) -> Vec<Vec<f64>> {
        match self {
            XAxis::Time => linear_ticks(lo, hi),
            XAxis::Frequency => {
                let (lo, hi) = (10f64.powf(lo), 10f64.powf(hi));
                let mantissas: [&[f64]; 3] = [&[1.0, 2.0, 5.0], &[1.0, 3.0], &[1.0]];
                mantissas
                    .iter()
                    .map(|m| {
                        (-3..=4)
                            .flat_map(|e| m.iter().map(move |k| k * 10f64.powi(e)))
                            .filter(|f| *f > lo * 1.000_001 && *f < hi / 1.000_001)
                            .map(f64::log10)
                            .collect()
                    })
                    .collect()
            }
        }
    }

    /// A tick's label: the time with the decimals of `step` (s), the
    /// frequency as short as it is exact (Hz).
    fn label(self, v: f64, decimals: usize) -> String {
        match self {
            XAxis::Time => format!("{v:.decimals$}"),
            XAxis::Frequency => trimmed(10f64.powf(v), 3),
        }
    }
}

/// Multiples of 1, 2 and 5 × 10^k inside `[lo, hi]`, for every step that
/// leaves 2 to 10 intervals, and the middle where it has at most two
/// significant digits (a 60 s run: 0, 30, 60); the most values first.
fn linear_ticks(lo: f64, hi: f64) -> Vec<Vec<f64>> {
    let span = hi - lo;
    if !(span > 0.0 && span.is_finite()) {
        return Vec::new();
    }
    let e0 = (span / 10.0).log10().floor() as i32;
    let mut out = Vec::new();
    for e in e0..=e0 + 2 {
        for m in [1.0, 2.0, 5.0] {
            let step = m * 10f64.powi(e);
            let n = span / step;
            if !(1.0..=10.0).contains(&n) {
                continue;
            }
            let first = (lo / step).ceil() as i64;
            let ticks = (first..)
                .map(|k| k as f64 * step)
                .take_while(|v| *v <= hi + step * 1e-9)
                .collect();
            out.push(ticks);
        }
    }
    let mid = 0.5 * (lo + hi);
    let unit = 10f64.powi(mid.abs().log10().floor() as i32 - 1);
    if mid != 0.0 && ((mid / unit).round() - mid / unit).abs() < 1e-9 {
        out.push(vec![lo, mid, hi]);
    }
    out.sort_by_key(|t| std::cmp::Reverse(t.len()));
    out
}

/// Decimals that show every multiple of `step` exactly (0.5 → 1, 20 → 0).
fn step_decimals(step: f64) -> usize {
    if step <= 0.0 || !step.is_finite() {
        return 0;
    }
    let mut d = 0;
    while d < 6
        && ((step * 10f64.powi(d as i32)).round() - step * 10f64.powi(d as i32)).abs() > 1e-6
    {
        d += 1;
    }
    d
}

/// Columns kept free between two tick labels.
const TICK_GAP: usize = 3;

/// The x axis's tick labels as (first column, text) within `width`
/// columns, the first column at `lo` and the last at `hi`: both ends
/// always (the window shown), and between them the densest set of round
/// values whose labels keep [`TICK_GAP`] columns apart (and that has at
/// most one value every 7 columns), each under the column that the
/// chart draws its value in (that of ratatui's braille canvas).
fn x_tick_labels(axis: XAxis, lo: f64, hi: f64, width: usize) -> Vec<(usize, String)> {
    if width < 2 || hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
        return Vec::new();
    }
    let column = |v: f64| -> usize {
        let dots = ((v - lo) / (hi - lo) * (2 * width - 1) as f64)
            .round()
            .max(0.0) as usize;
        (dots / 2).min(width - 1)
    };
    // Where a label centred on `col` starts, kept inside the axis.
    let start = |col: usize, text: &str| -> usize {
        let w = width_of(text);
        col.saturating_sub(w.saturating_sub(1) / 2)
            .min(width.saturating_sub(w))
    };
    let candidates = axis.candidates(lo, hi);
    for ticks in &candidates {
        if ticks.len() > width / 7 + 1 {
            continue;
        }
        let decimals = match ticks.as_slice() {
            [a, b, ..] => step_decimals(b - a),
            _ => 0,
        };
        // An end that is not a tick shows a digit more than the ticks
        // (a run that stopped at 3.417 s: `3.42`, not `3`).
        let near = |v: f64| ticks.iter().any(|t| (t - v).abs() <= (hi - lo) * 1e-9);
        let end_label = |v: f64| {
            if near(v) || axis == XAxis::Frequency {
                axis.label(v, decimals)
            } else {
                trimmed(v, decimals.max(significant_decimals(v, 3)))
            }
        };
        let first = end_label(lo);
        let last = end_label(hi);
        if width_of(&first) + TICK_GAP + width_of(&last) > width {
            continue;
        }
        let first_end = width_of(&first);
        let last_start = width - width_of(&last);
        let mut labels = vec![(0, first)];
        let mut fits = true;
        let mut prev_end = first_end;
        for &t in ticks {
            if (t - lo).abs() <= (hi - lo) * 1e-9 || (t - hi).abs() <= (hi - lo) * 1e-9 {
                continue;
            }
            let text = axis.label(t, decimals);
            let at = start(column(t), &text);
            let end = at + width_of(&text);
            let crowds_first = at < first_end + TICK_GAP;
            let crowds_last = end + TICK_GAP > last_start;
            if (crowds_first && near(lo)) || (crowds_last && near(hi)) {
                // Evenly spaced values up to a round end: all or none.
                fits = false;
                break;
            }
            if crowds_first || crowds_last {
                // Crowding an end that is not a round value (a run that
                // stopped early): the end keeps its label.
                continue;
            }
            if at < prev_end + TICK_GAP {
                fits = false;
                break;
            }
            labels.push((at, text));
            prev_end = end;
        }
        if fits {
            labels.push((last_start, last));
            return labels;
        }
    }
    // No round values fit between the ends: the ends alone, if they fit.
    let end = |v: f64| match axis {
        XAxis::Time => trimmed(v, significant_decimals(v, 3)),
        XAxis::Frequency => axis.label(v, 0),
    };
    let (first, last) = (end(lo), end(hi));
    if width_of(&first) + 1 + width_of(&last) <= width {
        let at = width - width_of(&last);
        vec![(0, first), (at, last)]
    } else {
        Vec::new()
    }
}

/// `v` with at most `decimals` decimals, trailing zeros left out (`20`, `3.42`).
fn trimmed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Decimals that give `v` `digits` significant digits (3.417, 3 → 2; 150 → 0).
fn significant_decimals(v: f64, digits: i32) -> usize {
    if v == 0.0 || !v.is_finite() {
        return 0;
    }
    (digits - 1 - v.abs().log10().floor() as i32).max(0) as usize
}

/// Draws the x axis's tick labels and title over the chart that
/// [`draw_plot`] rendered in `area`: ratatui spreads labels evenly over
/// the axis whatever their values, so the chart gets empty ones (which
/// keep its label row and axis line) and the labels go here, each under
/// its value. The title is written on the axis line, at its right end.
fn draw_x_axis(frame: &mut Frame, area: Rect, y_labels: &[String], axis: XAxis, bounds: [f64; 2]) {
    // The chart's layout (ratatui's `Chart::layout`): inside the border,
    // the y labels (at most a third of the width), the y axis, the graph;
    // the label row at the bottom, the axis line above it.
    let inner = Block::bordered().inner(area);
    if inner.height < 3 || inner.width < 4 {
        return;
    }
    let y_w = y_labels.iter().map(|l| width_of(l)).max().unwrap_or(0) as u16;
    let left = y_w.min(inner.width / 3);
    let graph_x = inner.x + left + 1;
    if graph_x >= inner.right() {
        return;
    }
    let graph_w = inner.right() - graph_x;
    let (axis_row, label_row) = (inner.bottom() - 2, inner.bottom() - 1);
    let mut labels = x_tick_labels(axis, bounds[0], bounds[1], graph_w as usize);
    let [long, short] = axis.titles();
    let title = [long, short]
        .into_iter()
        .find(|t| width_of(t) + 2 + 6 <= graph_w as usize);
    if title.is_none() {
        // No room for a title: the unit goes after the last value
        // (`20 s`), where it does not crowd the one before.
        let n = labels.len();
        if n >= 2 {
            let with_unit = format!("{} {}", labels[n - 1].1, axis.unit());
            let prev_end = labels[n - 2].0 + width_of(&labels[n - 2].1);
            if let Some(at) = (graph_w as usize).checked_sub(width_of(&with_unit))
                && at > prev_end
            {
                labels[n - 1] = (at, with_unit);
            }
        }
    }
    let buf = frame.buffer_mut();
    for (at, text) in labels {
        buf.set_string(graph_x + at as u16, label_row, text, Style::new());
    }
    if let Some(title) = title {
        let text = format!(" {title} ");
        // One dash of the line after it, as a block's title has.
        let x = inner.right() - 1 - width_of(&text) as u16;
        buf.set_string(x, axis_row, text, Style::new());
    }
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
    // Ratatui spreads the labels over the graph's rows: with fewer than
    // five, the middle one would land on the bottom row, over the lowest.
    let graph_rows = area.height.saturating_sub(4);
    let values = if graph_rows >= 5 {
        vec![lo, 0.5 * (lo + hi), hi]
    } else {
        vec![lo, hi]
    };
    let y_labels = if plot.y_log {
        values
            .iter()
            .map(|v| format!("{:.0e}", 10f64.powf(*v)))
            .collect()
    } else {
        axis_labels(&values)
    };
    let mut datasets = Vec::new();
    // Previous run first so the current curves draw over it.
    for c in plot.curves.iter().filter(|c| c.previous) {
        datasets.push(
            Dataset::default()
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(PREVIOUS)
                .data(&c.points),
        );
    }
    let current: Vec<&Curve> = plot.curves.iter().filter(|c| !c.previous).collect();
    let color = |i: usize| Style::new().fg(PALETTE[i % PALETTE.len()]);
    let legend = Legend::for_chart(&current, area, &y_labels);
    for (i, c) in current.iter().enumerate() {
        let mut dataset = Dataset::default()
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(color(i))
            .data(&c.points);
        if matches!(legend, Legend::InGraph) {
            // Ratatui draws its legend box over the curves without clearing
            // it: names padded to the widest fill the box, so no curve shows
            // through beside a short one (`│cabin⣴│`).
            dataset = dataset.name(padded(&c.name, legend_name_width(&current)));
        }
        datasets.push(dataset);
    }
    let mut block = Block::bordered().title(chart_title(&plot, area.width));
    if let Legend::InBorder(names) = &legend {
        let mut spans = Vec::new();
        for (i, name) in names.iter().enumerate() {
            spans.push(Span::raw(" "));
            spans.push(Span::styled(name.clone(), color(i)));
        }
        // The grey curves, where there is room after the names (and the
        // border's corners and a dash on each side).
        let previous = Span::styled(PREVIOUS_LABEL, PREVIOUS);
        let used: usize = spans.iter().map(Span::width).sum::<usize>() + 1 + 4;
        if plot.curves.iter().any(|c| c.previous)
            && used + 1 + previous.width() <= area.width as usize
        {
            spans.push(Span::raw(" "));
            spans.push(previous);
        }
        spans.push(Span::raw(" "));
        block = block.title_bottom(Line::from(spans));
    }
    let chart = Chart::new(datasets)
        .block(block)
        .x_axis(
            Axis::default()
                .bounds(plot.x_bounds)
                // Placeholders: `draw_x_axis` writes the labels.
                .labels(["", ""])
                .style(Style::new().dark_gray()),
        )
        .y_axis(
            Axis::default()
                .bounds([lo, hi])
                .labels(y_labels.clone())
                .style(Style::new().dark_gray()),
        )
        .legend_position(matches!(legend, Legend::InGraph).then_some(LegendPosition::TopRight))
        // Whether it is shown is decided in `Legend::for_chart`.
        .hidden_legend_constraints((Constraint::Ratio(1, 1), Constraint::Ratio(1, 1)));
    frame.render_widget(chart, area);
    draw_x_axis(frame, area, &y_labels, plot.x_axis, plot.x_bounds);
}

/// Where a chart names its curves.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Legend {
    /// In the bottom border, one colored name after the other (the names,
    /// or where they do not fit their initials: `fl fr rl rr`): covers no
    /// data.
    InBorder(Vec<String>),
    /// Ratatui's box in the top right corner of the graph.
    InGraph,
    /// Neither fits: a box would hide too much of a small chart.
    Hidden,
}

impl Legend {
    fn for_chart(curves: &[&Curve], area: Rect, y_labels: &[String]) -> Legend {
        if curves.is_empty() {
            return Legend::Hidden;
        }
        // ` a b c `, and the border keeps its corners and a dash on each side.
        let fits_border = |names: &[String]| {
            names.iter().map(|n| width_of(n) + 1).sum::<usize>() + 1 + 4 <= area.width as usize
        };
        let names: Vec<String> = curves.iter().map(|c| c.name.clone()).collect();
        if fits_border(&names) {
            return Legend::InBorder(names);
        }
        let short: Vec<String> = curves.iter().map(|c| initials(&c.name)).collect();
        let distinct = short.iter().collect::<std::collections::HashSet<_>>().len() == short.len();
        if distinct && fits_border(&short) {
            return Legend::InBorder(short);
        }
        // The graph: inside the border, right of the y labels and axis,
        // above the x axis and its labels.
        let y_w = y_labels.iter().map(|l| width_of(l)).max().unwrap_or(0);
        let graph_w = (area.width as usize).saturating_sub(2 + y_w + 1);
        let graph_h = (area.height as usize).saturating_sub(2 + 2);
        let (box_w, box_h) = (legend_name_width(curves) + 2, curves.len() + 2);
        // A box is worth it while it hides at most a sixth of the graph.
        if box_w <= graph_w && box_h <= graph_h && 6 * box_w * box_h <= graph_w * graph_h {
            Legend::InGraph
        } else {
            Legend::Hidden
        }
    }
}

/// The first letters of a name's parts: `front_left` → `fl`,
/// `rear_right_wheel` → `rrw`; a name of one part stays whole.
fn initials(name: &str) -> String {
    let parts: Vec<&str> = name
        .split(['_', ' ', '-', '.'])
        .filter(|p| !p.is_empty())
        .collect();
    if parts.len() < 2 {
        return name.to_string();
    }
    parts.iter().filter_map(|p| p.chars().next()).collect()
}

fn legend_name_width(curves: &[&Curve]) -> usize {
    curves.iter().map(|c| width_of(&c.name)).max().unwrap_or(0)
}

/// `s` padded with spaces to `width` columns.
fn padded(s: &str, width: usize) -> String {
    format!("{s}{}", " ".repeat(width.saturating_sub(width_of(s))))
}

/// ` Title [unit] `, or the short title where the long one would be cut
/// (`Tyre force [k`): the unit always shows.
fn chart_title(plot: &Plot, width: u16) -> String {
    let with_unit = |t: &str| match (t.is_empty(), plot.unit.is_empty()) {
        (_, true) => format!(" {t} "),
        (true, false) => format!(" [{}] ", plot.unit),
        (false, false) => format!(" {t} [{}] ", plot.unit),
    };
    let room = (width as usize).saturating_sub(2);
    [plot.title, plot.short_title, ""]
        .into_iter()
        .map(with_unit)
        .find(|t| width_of(t) <= room)
        .unwrap_or_else(|| with_unit(""))
}

/// The unit with the SI prefix (m, none, k, M) that puts `largest` at or
/// above 1 (below 1000), and the factor that converts values to it.
fn prefixed(unit: &str, largest: f64) -> (String, f64) {
    let (prefix, factor) = match largest {
        l if l >= 1e6 => ("M", 1e-6),
        l if l >= 1e3 => ("k", 1e-3),
        l if l >= 1.0 || l == 0.0 => ("", 1.0),
        _ => ("m", 1e3),
    };
    (format!("{prefix}{unit}"), factor)
}

/// `v` in `unit` with the prefix that suits it, three significant digits:
/// `3.05 kN`, `17.3 N`, `512 mJ`.
fn with_prefix(v: f64, unit: &str) -> String {
    let (unit, factor) = prefixed(unit, v.abs());
    let x = v * factor;
    let digits = match x.abs() {
        a if a >= 100.0 => 0,
        a if a >= 10.0 => 1,
        _ => 2,
    };
    format!("{x:.digits$} {unit}")
}

/// Labels of one axis in one format, fit for the largest of them: as many
/// decimals as it needs (`-1.22 / -0.02 / 1.17`, `-0.024 / 0.026`), or all
/// with an exponent where even that is too small.
fn axis_labels(values: &[f64]) -> Vec<String> {
    let largest = values.iter().map(|v| v.abs()).fold(0.0_f64, f64::max);
    if largest == 0.0 {
        return values.iter().map(|_| "0".to_string()).collect();
    }
    let decimals = match largest {
        a if a >= 100.0 => Some(0),
        a if a >= 10.0 => Some(1),
        a if a >= 0.1 => Some(2),
        // 0.026 → 3 decimals, down to 1e-4.
        a if a >= 1e-4 => Some((-a.log10()).ceil() as usize + 1),
        _ => None,
    };
    values
        .iter()
        .map(|v| match decimals {
            Some(d) => {
                let s = format!("{v:.d$}");
                // No `-0.00`.
                if s.trim_start_matches('-')
                    .chars()
                    .all(|c| c == '0' || c == '.')
                {
                    format!("{:.d$}", 0.0)
                } else {
                    s
                }
            }
            None => format!("{v:.1e}"),
        })
        .collect()
}

/// Series of one run for the time view, scaled for display.
fn time_series(fin: &Finished, which: usize) -> Vec<(String, &[f64])> {
    let out = &fin.result.output;
    let model = &fin.result.sim.model;
    match which {
        0 => out
            .tyres
            .iter()
            .map(|t| (t.name.clone(), t.force_n.as_slice()))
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
            .map(|(s, d)| (model.bodies[d.body].name.clone(), s.acceleration.as_slice()))
            .collect(),
        2 => out
            .springs
            .iter()
            .map(|s| (s.name.clone(), s.travel_m.as_slice()))
            .collect(),
        _ => out
            .dampers
            .iter()
            .map(|d| (d.name.clone(), d.energy_j.as_slice()))
            .collect(),
    }
}

fn draw_time(app: &App, frame: &mut Frame, area: Rect) {
    let Some(cur) = app.current.as_ref() else {
        let text = if app.problems.is_empty() {
            "running the first simulation…"
        } else {
            "no model yet: fix the errors below (the file is watched)"
        };
        frame.render_widget(Paragraph::new(text).block(Block::bordered()), area);
        return;
    };
    let [top, bottom] = Layout::vertical([Constraint::Fill(1), Constraint::Fill(1)]).areas(area);
    let [a, b] = Layout::horizontal([Constraint::Fill(1), Constraint::Fill(1)]).areas(top);
    let [c, d] = Layout::horizontal([Constraint::Fill(1), Constraint::Fill(1)]).areas(bottom);
    // SI units, scaled per chart to what the current run's values need
    // (a truck's tyre forces in kN, the normalised golden car's in N).
    let specs = [
        (("Tyre force", "Tyre F"), "N", true),
        (("Body acceleration", "Accel"), "m/s²", false),
        (("Suspension travel", "Travel"), "m", true),
        (("Damper energy", "Energy"), "J", true),
    ];
    let t_end = cur
        .result
        .output
        .time_s
        .last()
        .copied()
        .unwrap_or(1.0)
        .max(1e-9);
    for (i, (cell, ((title, short_title), si_unit, scaled))) in
        [a, b, c, d].into_iter().zip(specs).enumerate()
    {
        let buckets = cell.width.saturating_sub(10).max(1) as usize * 2;
        let sampled = |fin: &Finished, previous: bool| -> Vec<Curve> {
            time_series(fin, i)
                .into_iter()
                .map(|(name, y)| Curve {
                    name,
                    points: downsample(&fin.result.output.time_s, y, buckets),
                    previous,
                })
                .collect()
        };
        let mut curves = app
            .previous
            .as_ref()
            .map(|prev| sampled(prev, true))
            .unwrap_or_default();
        let current = sampled(cur, false);
        // The buckets keep each one's extremes: the largest value is among them.
        let largest = current
            .iter()
            .flat_map(|c| &c.points)
            .map(|&(_, y)| y.abs())
            .filter(|y| y.is_finite())
            .fold(0.0_f64, f64::max);
        curves.extend(current);
        let (unit, factor) = if scaled {
            prefixed(si_unit, largest)
        } else {
            (si_unit.to_string(), 1.0)
        };
        for p in curves.iter_mut().flat_map(|c| c.points.iter_mut()) {
            p.1 *= factor;
        }
        draw_plot(
            frame,
            cell,
            Plot {
                title,
                short_title,
                unit: &unit,
                curves,
                x_bounds: [0.0, t_end],
                x_axis: XAxis::Time,
                y_log: false,
            },
        );
    }
}

/// Picks a curve's x and y values out of a run.
type Pick<'a> = dyn Fn(&Finished) -> (Vec<f64>, Vec<f64>) + 'a;

fn draw_frequency(app: &App, frame: &mut Frame, area: Rect) {
    let Some(cur) = app.current.as_ref() else {
        return;
    };
    let [top, bottom] = Layout::vertical([Constraint::Fill(1), Constraint::Fill(1)]).areas(area);
    let [a, b] = Layout::horizontal([Constraint::Fill(1), Constraint::Fill(1)]).areas(top);
    let (f_lo, f_hi) = (0.3f64.log10(), 40f64.log10());
    let runs: Vec<(&Finished, bool)> = app
        .previous
        .iter()
        .map(|p| (p.as_ref(), true))
        .chain(std::iter::once((cur.as_ref(), false)))
        .collect();
    let curve =
        |runs: &[(&Finished, bool)], name: &str, pick: &Pick<'_>, log_y: bool| -> Vec<Curve> {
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
    // The chosen tyre and body, by name in every run (a run of another
    // preset may not have them).
    let k = app.frequency_output;
    let (tyre, body, road) = cur.spectra.choice(k);
    let name = |n: Option<&super::spectra::Named>| n.map(|n| n.name.clone()).unwrap_or_default();
    let (tyre_name, body_name) = (name(tyre), name(body));
    let find = |list: &[super::spectra::Named], name: &str| -> Vec<f64> {
        list.iter()
            .find(|n| n.name == name)
            .map(|n| n.values.clone())
            .unwrap_or_default()
    };
    let tyre_curves = curve(
        &runs,
        &tyre_name,
        &|f| {
            (
                f.spectra.freq_hz.clone(),
                find(&f.spectra.tyre_force_gains, &tyre_name)
                    .iter()
                    .map(|g| g / 1e3)
                    .collect(),
            )
        },
        false,
    );
    // The name first: narrow charts cut their titles.
    let tyre_title = format!("{tyre_name}: FRF tyre force");
    draw_plot(
        frame,
        a,
        Plot {
            title: &tyre_title,
            short_title: &tyre_name,
            unit: "kN/m",
            curves: tyre_curves,
            x_bounds: [f_lo, f_hi],
            x_axis: XAxis::Frequency,
            y_log: false,
        },
    );
    let body_curves = curve(
        &runs,
        &body_name,
        &|f| {
            (
                f.spectra.freq_hz.clone(),
                find(&f.spectra.body_accel_gains, &body_name),
            )
        },
        false,
    );
    let body_title = format!("{body_name}: FRF accel");
    draw_plot(
        frame,
        b,
        Plot {
            title: &body_title,
            short_title: &body_name,
            unit: "m/s² per m",
            curves: body_curves,
            x_bounds: [f_lo, f_hi],
            x_axis: XAxis::Frequency,
            y_log: false,
        },
    );
    let road_name = name(road);
    let psd = curve(
        &runs,
        "road",
        &|f| {
            (
                f.spectra.road_psd_freq_hz.clone(),
                find(&f.spectra.road_psds, &road_name),
            )
        },
        true,
    );
    let psd_title = format!("Road PSD under {road_name} (o: next tyre)");
    draw_plot(
        frame,
        bottom,
        Plot {
            title: &psd_title,
            short_title: "Road PSD",
            unit: "m²/Hz, log",
            curves: psd,
            x_bounds: [f_lo, f_hi],
            x_axis: XAxis::Frequency,
            y_log: true,
        },
    );
}

/// How the modes were linearised (see `spectra::analyse`), as long as
/// fits in `width`: tabulated dampers, if any, at the preset's speed.
fn modes_title(fin: &Finished, width: u16) -> String {
    let tables = fin
        .preset
        .model
        .dampers
        .iter()
        .any(|d| matches!(d.law, crate::model::DamperLaw::Table { .. }));
    let speed = params::display_value(fin.preset.linearisation_speed_mps);
    let variants = if tables {
        [
            format!(
                " Modes (linearised at equilibrium, mean damper coefficients, tables at ±{speed} m/s) "
            ),
            format!(" Modes (mean damper coefficients, tables at ±{speed} m/s) "),
            format!(" Modes (dampers: mean, tables ±{speed} m/s) "),
        ]
    } else {
        [
            " Modes (linearised at equilibrium, mean damper coefficients) ".to_string(),
            " Modes (mean damper coefficients) ".to_string(),
            " Modes (mean damping) ".to_string(),
        ]
    };
    let room = (width as usize).saturating_sub(2);
    let fits = variants.iter().find(|t| width_of(t) <= room).cloned();
    fits.unwrap_or_else(|| variants[2].clone())
}

/// A mode's name in `width` columns. Cut at the end, the full truck's
/// `front wheel hop (in phase)` and `(anti-phase)` would read the same:
/// the phase is kept (shortened) and the head cut instead.
fn mode_name(name: &str, width: usize) -> String {
    if width_of(name) <= width {
        return name.to_string();
    }
    let Some((head, phase)) = name.strip_suffix(')').and_then(|n| n.rsplit_once(" (")) else {
        return truncate(name, width);
    };
    let phase = match phase {
        "in phase" => "in",
        "anti-phase" => "anti",
        other => other,
    };
    let tail = format!(" ({phase})");
    let short = format!("{head}{tail}");
    if width_of(&short) <= width {
        return short;
    }
    match width.checked_sub(width_of(&tail)) {
        Some(room) if room >= 4 => format!("{}{tail}", truncate(head, room)),
        _ => truncate(&short, width),
    }
}

fn draw_modes(app: &App, frame: &mut Frame, area: Rect) {
    let narrow = area.width < 72;
    let Some(cur) = app.current.as_ref() else {
        frame.render_widget(Block::bordered().title(" Modes "), area);
        return;
    };
    let block = Block::bordered().title(modes_title(cur, area.width));
    let prev = app.previous.as_ref().map(|p| &p.modes);
    // The previous run's columns go first when the numbers would not fit
    // beside a readable name: # 2, name 12, f 6, ζ 5, prev 6 + 6, spaces 5.
    let inner = area.width.saturating_sub(2);
    let with_prev = prev.is_some() && (!narrow || inner >= 42);
    let mut header: Vec<&str> = if narrow {
        vec!["#", "dominant DOF", "f [Hz]", "ζ [-]", "prev f", "prev ζ"]
    } else {
        vec![
            "#",
            "dominant DOF",
            "f [Hz]",
            "ζ [-]",
            "prev f [Hz]",
            "prev ζ [-]",
        ]
    };
    // The mode's name takes what the numbers leave (it used to get nothing at 80 columns).
    let mut widths = if narrow {
        vec![
            Constraint::Length(2),
            Constraint::Min(8),
            Constraint::Length(6),
            Constraint::Length(5),
            Constraint::Length(6),
            Constraint::Length(6),
        ]
    } else {
        vec![
            Constraint::Length(3),
            Constraint::Fill(2),
            Constraint::Length(9),
            Constraint::Length(8),
            Constraint::Length(12),
            Constraint::Length(11),
        ]
    };
    if !with_prev {
        header.truncate(4);
        widths.truncate(4);
    }
    // What the name column gets: the rest, with a `…` where it is cut.
    let numbers: u16 = if narrow { 2 + 6 + 5 } else { 3 + 9 + 8 }
        + if with_prev {
            if narrow { 12 } else { 23 }
        } else {
            0
        };
    let name_width = inner.saturating_sub(numbers + widths.len() as u16 - 1) as usize;
    let rows = cur.modes.iter().enumerate().map(|(i, m)| {
        let mut cells = vec![
            Cell::from(format!("{}", i + 1)),
            Cell::from(mode_name(&m.name, name_width.max(1))),
            Cell::from(format!("{:.3}", m.frequency_hz)),
            Cell::from(format!("{:.3}", m.damping_ratio)),
        ];
        if with_prev {
            let p = prev.and_then(|p| p.get(i));
            cells.push(
                Cell::from(
                    p.map(|p| format!("{:.3}", p.frequency_hz))
                        .unwrap_or_default(),
                )
                .dark_gray(),
            );
            cells.push(
                Cell::from(
                    p.map(|p| format!("{:.3}", p.damping_ratio))
                        .unwrap_or_default(),
                )
                .dark_gray(),
            );
        }
        Row::new(cells)
    });
    frame.render_widget(
        Table::new(rows, widths)
            .header(Row::new(header).bold())
            .block(block),
        area,
    );
}

/// One column of a metrics table: drop_rank 0 is never dropped; when the
/// tables do not fit, the highest rank goes first.
#[derive(Clone)]
struct Col {
    header: &'static str,
    cells: Vec<String>,
    drop_rank: u8,
}

impl Col {
    fn width(&self) -> usize {
        self.cells
            .iter()
            .map(|c| width_of(c))
            .chain(std::iter::once(width_of(self.header)))
            .max()
            .unwrap_or(0)
    }
}

fn table_width(cols: &[Col], spacing: usize) -> usize {
    cols.iter().map(Col::width).sum::<usize>() + cols.len().saturating_sub(1) * spacing
}

/// The tyre and damper tables of the metrics panel, and the lines below them.
struct MetricsLayout {
    tyres: Vec<Col>,
    dampers: Vec<Col>,
    /// Between columns: 2 when there is room, else 1.
    spacing: usize,
    lines: Vec<Note>,
}

/// A line below the metrics tables, and how much it matters when the
/// panel lacks rows: the higher `keep`, the later it goes.
struct Note {
    line: Line<'static>,
    keep: u8,
}

/// What makes the run doubtful (a step above the stability limit, …).
const KEEP_WARNING: u8 = 3;
/// The comfort at the seat the preset's `[run.seat]` asks for.
const KEEP_SEAT: u8 = 2;
/// The dampers' total power, when their table did not fit; the bodies' comfort.
const KEEP_SUMMARY: u8 = 1;
/// Totals of the tables above (rolling resistance, energy).
const KEEP_TOTALS: u8 = 0;

/// The notes that fit in `rows`, most important first, shown in their
/// order; and how many did not fit.
fn fit_notes(notes: &[Note], rows: usize) -> (Vec<Line<'static>>, usize) {
    let mut order: Vec<usize> = (0..notes.len()).collect();
    // Stable: of equal importance, the earlier line stays.
    order.sort_by_key(|&i| std::cmp::Reverse(notes[i].keep));
    let mut kept: Vec<usize> = order.into_iter().take(rows).collect();
    kept.sort();
    let lines = kept.iter().map(|&i| notes[i].line.clone()).collect();
    (lines, notes.len() - kept.len())
}

/// Names are cut (with `…`) before a column of numbers is dropped, but not
/// below this: `front_righ…` still tells the tyres apart.
const NAME_MIN: usize = 11;

/// Cut the longer table's names (its first column) by up to `over`
/// columns, not below [`NAME_MIN`]; false if neither can be cut.
fn shorten_names(tyres: &mut [Col], dampers: &mut [Col], over: usize) -> bool {
    let name_width = |cols: &[Col]| cols.first().map_or(0, Col::width);
    let longer = if name_width(tyres) >= name_width(dampers) {
        tyres
    } else {
        dampers
    };
    let Some(names) = longer.first_mut() else {
        return false;
    };
    let width = names.width();
    if width <= NAME_MIN {
        return false;
    }
    let to = width.saturating_sub(over).max(NAME_MIN);
    for cell in &mut names.cells {
        *cell = truncate(cell, to);
    }
    true
}

impl MetricsLayout {
    /// The tables' rows, their header included.
    fn table_rows(&self) -> usize {
        let rows = |cols: &[Col]| cols.first().map_or(0, |c| c.cells.len());
        rows(&self.tyres).max(rows(&self.dampers)) + 1
    }
}

/// Space between the two tables.
const TABLE_GAP: usize = 3;

/// The damage column's header, and where there is room for it, the long one.
const DAMAGE: &str = "damage";
const DAMAGE_LONG: &str = "damage E[(F/F0)⁴]";

fn metrics_layout(fin: &Finished, width: usize) -> MetricsLayout {
    let m = &fin.result.metrics;
    let s = &fin.result.summary;
    let tyres = &m.damage.tyres;
    let rms = |name: &str, fallback: f64| {
        s.tyres
            .iter()
            .find(|x| x.name == name)
            .map(|x| x.rms_dynamic_n)
            .unwrap_or(fallback)
    };
    let static_load = |name: &str| {
        s.tyres
            .iter()
            .find(|x| x.name == name)
            .map(|x| x.static_n)
            .unwrap_or(0.0)
    };
    let airborne = |name: &str| {
        s.tyres
            .iter()
            .find(|x| x.name == name)
            .map(|x| x.contact_loss_fraction)
            .unwrap_or(0.0)
    };
    let mut tyre_cols = vec![
        Col {
            header: "tyre",
            cells: tyres.iter().map(|t| t.name.clone()).collect(),
            drop_rank: 0,
        },
        // The static load F0 the ratios are of (it follows mass edits).
        Col {
            header: "static F0",
            cells: tyres
                .iter()
                .map(|t| with_prefix(static_load(&t.name), "N"))
                .collect(),
            // Before c_r and RMS dyn, it goes to a line below the tables.
            drop_rank: 7,
        },
        Col {
            header: "DLC",
            cells: tyres.iter().map(|t| format!("{:.4}", t.dlc)).collect(),
            drop_rank: 3,
        },
        Col {
            header: "RMS dyn",
            cells: tyres
                .iter()
                .map(|t| with_prefix(rms(&t.name, t.rms_dynamic_n), "N"))
                .collect(),
            drop_rank: 5,
        },
        Col {
            header: DAMAGE,
            cells: tyres
                .iter()
                .map(|t| format!("{:.4}", t.damage_ratio))
                .collect(),
            drop_rank: 4,
        },
        // Share of the time the tyre is off the road (wheel hop).
        Col {
            header: "airborne",
            cells: tyres
                .iter()
                .map(|t| format!("{:.1} %", 100.0 * airborne(&t.name)))
                .collect(),
            drop_rank: 8,
        },
    ];
    let c_r = |name: &str| {
        m.energy
            .items
            .iter()
            .find(|i| i.name == name)
            .map(|i| i.c_r)
            .unwrap_or(0.0)
    };
    let mut damper_cols = vec![
        Col {
            header: "damper",
            cells: s.dampers.iter().map(|d| d.name.clone()).collect(),
            drop_rank: 0,
        },
        Col {
            header: "mean power",
            cells: s
                .dampers
                .iter()
                .map(|d| format!("{:.1} W", d.mean_power_w))
                .collect(),
            drop_rank: 2,
        },
        Col {
            header: "c_r",
            cells: s
                .dampers
                .iter()
                .map(|d| format!("{:.2e}", c_r(&d.name)))
                .collect(),
            drop_rank: 6,
        },
    ];
    let every_tyre_col = tyre_cols.clone();
    // Drop the least important columns until both tables fit side by side.
    let fits = |t: &[Col], d: &[Col], spacing: usize| {
        table_width(t, spacing) + TABLE_GAP + table_width(d, spacing) <= width
    };
    while !fits(&tyre_cols, &damper_cols, 1) {
        let over = table_width(&tyre_cols, 1) + TABLE_GAP + table_width(&damper_cols, 1) - width;
        if shorten_names(&mut tyre_cols, &mut damper_cols, over) {
            continue;
        }
        let worst = |cols: &[Col]| {
            cols.iter()
                .enumerate()
                .filter(|(_, c)| c.drop_rank > 0)
                .max_by_key(|(_, c)| c.drop_rank)
                .map(|(i, c)| (c.drop_rank, i))
        };
        match (worst(&tyre_cols), worst(&damper_cols)) {
            (Some((a, i)), Some((b, _))) if a >= b => {
                tyre_cols.remove(i);
            }
            (_, Some((_, j))) => {
                damper_cols.remove(j);
            }
            (Some((_, i)), None) => {
                tyre_cols.remove(i);
            }
            (None, None) => break,
        }
    }
    // Where the columns left room: the damage column says what it is.
    let widen = |cols: &mut [Col], fits: &dyn Fn(&[Col]) -> bool| {
        if let Some(i) = cols.iter().position(|c| c.header == DAMAGE) {
            cols[i].header = DAMAGE_LONG;
            if !fits(cols) {
                cols[i].header = DAMAGE;
            }
        }
    };
    // Side by side, a table of names alone says nothing: then the tyres
    // take the whole width and the dampers' power is one line below.
    let mut damper_line = None;
    if !damper_cols.is_empty()
        && !s.dampers.is_empty()
        && (tyre_cols.len() < 2 || damper_cols.len() < 2)
    {
        tyre_cols = every_tyre_col;
        while table_width(&tyre_cols, 1) > width {
            let Some(worst) = tyre_cols
                .iter()
                .enumerate()
                .filter(|(_, c)| c.drop_rank > 0)
                .max_by_key(|(_, c)| c.drop_rank)
                .map(|(i, _)| i)
            else {
                break;
            };
            tyre_cols.remove(worst);
        }
        widen(&mut tyre_cols, &|t| table_width(t, 1) <= width);
        let total: f64 = s.dampers.iter().map(|d| d.mean_power_w).sum();
        damper_line = Some(format!("dampers Σ {} mean", with_prefix(total, "W")));
        damper_cols.clear();
    } else {
        widen(&mut tyre_cols, &|t| fits(t, &damper_cols, 1));
    }
    // The static loads, where their column went: their range.
    let static_line = (!tyre_cols.iter().any(|c| c.header == "static F0") && !tyres.is_empty())
        .then(|| {
            let loads: Vec<f64> = tyres.iter().map(|t| static_load(&t.name)).collect();
            let lo = loads.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = loads.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            if with_prefix(lo, "N") == with_prefix(hi, "N") {
                format!("static F0 {}", with_prefix(lo, "N"))
            } else {
                format!(
                    "static F0 {} – {}",
                    with_prefix(lo, "N"),
                    with_prefix(hi, "N")
                )
            }
        });
    // Totals and comfort under both tables, packed into as few lines as fit.
    let totals = [
        format!(
            "c_r damping {:.3e} · tyre {:.3e}",
            m.energy.c_r_damp, m.energy.c_r_tyre
        ),
        format!(
            "dissipated {} · {}/km",
            with_prefix(m.energy.dissipated_j, "J"),
            with_prefix(m.energy.kwh_per_km * 1e3, "Wh"),
        ),
    ];
    // What makes the run doubtful first (a step above the stability
    // limit, an energy balance that does not close, a road too short).
    let mut lines: Vec<Note> = fin
        .result
        .all_warnings(&fin.preset)
        .iter()
        .flat_map(|w| wrap(w, width, "  "))
        .map(|l| Note {
            line: Line::from(l).yellow(),
            keep: KEEP_WARNING,
        })
        .collect();
    let totals: Vec<(String, u8)> = damper_line
        .map(|l| (l, KEEP_SUMMARY))
        .into_iter()
        .chain(static_line.map(|l| (l, KEEP_TOTALS)))
        .chain(totals.map(|t| (t, KEEP_TOTALS)))
        .collect();
    lines.extend(pack(&totals, width).into_iter().map(|(l, keep)| Note {
        line: Line::from(truncate(&l, width)).dark_gray(),
        keep,
    }));
    // The seat, when the preset asks for one, comes last (after the bodies).
    let seat = fin.preset.seat.is_some().then(|| m.comfort.len() - 1);
    let comfort: Vec<(String, u8)> = m
        .comfort
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let text =
                |name: &str| format!("{name} a_w {:.3} m/s², {}", c.weighted_rms_mps2, c.label);
            let mut line = text(&c.name);
            if width_of(&line) > width {
                // `seat (body at x = 2.37 m, y = 0.6 m)` → `seat`: the label stays whole.
                line = text(c.name.split(" (").next().unwrap_or(&c.name));
            }
            (
                line,
                if Some(i) == seat {
                    KEEP_SEAT
                } else {
                    KEEP_SUMMARY
                },
            )
        })
        .collect();
    lines.extend(pack(&comfort, width).into_iter().map(|(l, keep)| Note {
        line: Line::from(truncate(&l, width)),
        keep,
    }));
    let spacing = if damper_cols.is_empty() {
        if table_width(&tyre_cols, 2) <= width {
            2
        } else {
            1
        }
    } else if fits(&tyre_cols, &damper_cols, 2) {
        2
    } else {
        1
    };
    MetricsLayout {
        tyres: tyre_cols,
        dampers: damper_cols,
        spacing,
        lines,
    }
}

/// Join items with ` · ` into lines of at most `width` columns (an item
/// longer than a line gets a line of its own); a line keeps the highest
/// `keep` of its items.
fn pack(items: &[(String, u8)], width: usize) -> Vec<(String, u8)> {
    let mut lines: Vec<(String, u8)> = Vec::new();
    for (item, keep) in items {
        match lines.last_mut() {
            Some((l, k)) if width_of(l) + 3 + width_of(item) <= width => {
                l.push_str(" · ");
                l.push_str(item);
                *k = (*k).max(*keep);
            }
            _ => lines.push((item.clone(), *keep)),
        }
    }
    lines
}

/// Rows the metrics panel needs inside its border at this width.
fn metrics_height(app: &App, width: usize) -> u16 {
    let Some(cur) = app.current.as_ref() else {
        return 5;
    };
    let l = metrics_layout(cur, width);
    (l.table_rows() + l.lines.len()) as u16
}

fn col_table(cols: &[Col], spacing: usize) -> Table<'static> {
    let rows = cols.first().map_or(0, |c| c.cells.len());
    let header = Row::new(cols.iter().map(|c| c.header).collect::<Vec<_>>()).bold();
    let body: Vec<Row> = (0..rows)
        .map(|r| Row::new(cols.iter().map(|c| c.cells[r].clone()).collect::<Vec<_>>()))
        .collect();
    let widths: Vec<Constraint> = cols
        .iter()
        .map(|c| Constraint::Length(c.width() as u16))
        .collect();
    Table::new(body, widths)
        .header(header)
        .column_spacing(spacing as u16)
}

fn draw_metrics(app: &App, frame: &mut Frame, area: Rect) {
    let mut block = Block::bordered().title(" Metrics ");
    let inner = block.inner(area);
    let Some(cur) = app.current.as_ref() else {
        frame.render_widget(block, area);
        return;
    };
    let l = metrics_layout(cur, inner.width as usize);
    let rows = l.table_rows() as u16;
    let [tables, below] =
        Layout::vertical([Constraint::Length(rows), Constraint::Fill(1)]).areas(inner);
    let (mut lines, cut) = fit_notes(&l.lines, below.height as usize);
    // A row to spare: what the tyre columns mean (the help has more).
    if lines.len() < below.height as usize {
        let legend = [
            "DLC = RMS dyn / F0 · damage = E[(F/F0)⁴], 1 = static · ? explains",
            "DLC = RMS dyn / F0 · damage = E[(F/F0)⁴] · ? explains",
            "? explains the metrics",
        ];
        if let Some(l) = legend.iter().find(|l| width_of(l) <= below.width as usize) {
            lines.push(Line::from(*l).dark_gray());
        }
    }
    if cut > 0 {
        // In the border: it takes no row from the lines.
        block = block.title_bottom(Line::from(format!(" … {cut} more (enlarge) ")).dark_gray());
    }
    frame.render_widget(block, area);
    let [left, right] = Layout::horizontal([
        Constraint::Length((table_width(&l.tyres, l.spacing) + TABLE_GAP) as u16),
        Constraint::Fill(1),
    ])
    .areas(tables);
    frame.render_widget(col_table(&l.tyres, l.spacing), left);
    frame.render_widget(col_table(&l.dampers, l.spacing), right);
    frame.render_widget(Paragraph::new(lines), below);
}

/// The error panel's (or a question's) lines: each message wrapped to the
/// width (its further lines start with `indent`), as many whole messages
/// as fit in `max_lines`, then `+N more`.
fn problem_lines(problems: &[String], width: usize, max_lines: usize, indent: &str) -> Vec<String> {
    let wrapped: Vec<Vec<String>> = problems.iter().map(|p| wrap(p, width, indent)).collect();
    let total: usize = wrapped.iter().map(Vec::len).sum();
    if total <= max_lines {
        return wrapped.into_iter().flatten().collect();
    }
    let mut out: Vec<String> = Vec::new();
    let mut shown = 0;
    for w in &wrapped {
        // Keep one line for `+N more`.
        if out.len() + w.len() + 1 > max_lines {
            break;
        }
        out.extend(w.iter().cloned());
        shown += 1;
    }
    if shown == 0 {
        // Not even the first one fits whole: as much of it as fits.
        out.extend(
            wrapped[0]
                .iter()
                .take(max_lines.saturating_sub(1).max(1))
                .cloned(),
        );
        shown = 1;
    }
    let more = problems.len() - shown;
    if more > 0 {
        out.push(format!("+{more} more"));
    }
    out
}

fn draw_problems(app: &App, frame: &mut Frame, area: Rect, lines: Vec<String>) {
    let title = match &app.problem_kind {
        Some(Problem::RunFailed) if app.current.is_none() => {
            " Run failed (no result yet) ".to_string()
        }
        Some(Problem::RunFailed) => " Run failed (last good result shown) ".to_string(),
        Some(Problem::OpenFailed(name)) => {
            format!(" {name} does not open ({} kept) ", file_name(&app.path))
        }
        _ if app.current.is_none() => " Preset errors (no good model yet) ".to_string(),
        _ => " Preset errors (last good model kept) ".to_string(),
    };
    let block = Block::bordered()
        .title(title)
        .border_style(Style::new().red());
    let lines: Vec<Line> = lines
        .into_iter()
        .map(|l| {
            if l.starts_with('+') {
                Line::from(l).red().bold()
            } else {
                Line::from(l).red()
            }
        })
        .collect();
    frame.render_widget(Paragraph::new(lines).block(block), area);
}

/// The status line(s). The newest message comes first after the state and
/// is never cut: if it does not fit beside the rest it wraps (up to three
/// lines). Then, while they fit: the typing hint, the selected parameter's
/// path (cut from the left) and the run time and key→screen latency.
fn status_lines(app: &App, width: usize) -> Vec<Line<'static>> {
    let state = if app.is_running() {
        Span::from(" running… ").black().on_yellow()
    } else {
        Span::from(" ready ").black().on_green()
    };
    let mut first = vec![state];
    let mut used = first[0].width();
    let mut more: Vec<Line<'static>> = Vec::new();
    if !app.status.is_empty() {
        let room = width.saturating_sub(used + 1);
        // Whole words only beside the state: the rest wraps at the
        // terminal's width, so a word (a URL) is broken only where it is
        // longer than a line, and never gets a space inside.
        let (head, rest) = head_words(&app.status, room.max(10));
        used += 1 + width_of(head);
        first.push(Span::from(format!(" {head}")).cyan());
        // Further lines start at column 1, as wide as the terminal.
        if !rest.is_empty() {
            let rest = wrap(rest, width.saturating_sub(1).max(10), "");
            let n = rest.len();
            for (i, l) in rest.into_iter().enumerate() {
                // At most three lines in all; the last one says if it is cut.
                if i == 1 && n > 2 {
                    more.push(
                        Line::from(format!(
                            " {}",
                            truncate(&format!("{l} …"), width.saturating_sub(1))
                        ))
                        .cyan(),
                    );
                    break;
                }
                more.push(Line::from(format!(" {l}")).cyan());
            }
            // The line is full: nothing else goes beside the message.
            used = width;
        }
    }
    let mut add = |text: String, style: Style, used: &mut usize| {
        let w = width_of(&text);
        if *used + w <= width {
            *used += w;
            first.push(Span::styled(text, style));
            true
        } else {
            false
        }
    };
    if let Mode::Editing { .. } = app.mode {
        add(
            " │ type a value (←→ Home End move), Enter applies, Esc cancels".into(),
            Style::new().yellow(),
            &mut used,
        );
    }
    if let Some(p) = app.selected_param() {
        let mut s = p.key.clone();
        if app.edits.contains_key(&p.key) {
            let base = p.show(p.base_value);
            s.push_str(&format!(" ({} {base})", p.origin_name()));
        } else if p.origin != params::Origin::File {
            s.push_str(&format!(" ({})", p.origin_name()));
        }
        let room = width.saturating_sub(used + 3);
        if room >= 12 {
            add(
                format!(" │ {}", truncate_left(&s, room)),
                Style::new(),
                &mut used,
            );
        }
    }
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
    if !timing.is_empty() {
        add(format!(" │ {timing}"), Style::new().dark_gray(), &mut used);
    }
    let mut lines = vec![Line::from(first)];
    lines.extend(more);
    lines
}

fn draw_help_bar(frame: &mut Frame, area: Rect) {
    let mut spans = Vec::new();
    for b in bar_entries(area.width as usize) {
        spans.push(Span::from(format!(" {} ", b.keys)).black().on_gray());
        spans.push(Span::from(format!("{} ", b.text)));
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

/// What the metrics panel's names mean: the help's "Metrics" part.
pub const METRICS_HELP: &[(&str, &str)] = &[
    (
        "static F0",
        "the tyre's static load (it follows the edits of masses)",
    ),
    (
        "DLC",
        "dynamic load coefficient: RMS dynamic tyre force / F0",
    ),
    ("RMS dyn", "RMS of the dynamic tyre force F − F0"),
    (
        "damage",
        "E[(F/F0)⁴]: road damage by the fourth power law, relative to the static load (1 = static)",
    ),
    ("airborne", "share of the time the tyre is out of contact"),
    (
        "c_r",
        "dissipated energy / (weight × distance): the roughness share of the rolling resistance coefficient",
    ),
    ("a_w", "ISO 2631-1 frequency-weighted RMS acceleration"),
];

/// The help overlay's lines at `width` columns: every key first (one line
/// each, cut where too narrow), then what the metrics mean, then notes.
fn help_lines(app: &App, width: usize) -> Vec<Line<'static>> {
    const KEY_W: usize = 10;
    let text_w = width.saturating_sub(KEY_W);
    let mut lines: Vec<Line> = help_rows()
        .map(|h| {
            Line::from(vec![
                Span::from(padded(h.keys, KEY_W)).bold(),
                Span::from(truncate(h.text, text_w)),
            ])
        })
        .collect();
    // Where the runs go (the viewer's URL, to copy): right after the keys.
    if let Some(info) = &app.stream_info {
        lines.push(Line::from(""));
        lines.extend(
            wrap(info, width, "")
                .into_iter()
                .map(|l| Line::from(l).cyan()),
        );
    }
    lines.push(Line::from(""));
    lines.push(Line::from("Metrics").bold());
    for (term, text) in METRICS_HELP {
        for (i, l) in wrap(text, text_w.max(10), "").into_iter().enumerate() {
            let head = if i == 0 { *term } else { "" };
            lines.push(Line::from(vec![
                Span::from(padded(head, KEY_W)).bold(),
                Span::from(l),
            ]));
        }
    }
    lines.push(Line::from(""));
    for note in [
        "Typing a value: ←→ Home End move the cursor, Backspace Del delete; \
         a value refused stays, selected: typing replaces it.",
        "Edits are --set overrides on the file; the file is watched and re-run on save.",
        "Grey curves: the previous run, for comparison.",
    ] {
        lines.extend(
            wrap(note, width, "")
                .into_iter()
                .map(|l| Line::from(l).dark_gray()),
        );
    }
    lines
}

fn draw_help_overlay(app: &App, frame: &mut Frame, area: Rect, scroll: usize) {
    // Wide enough for the stream's URL on a line of its own (to copy it whole).
    let longest_word = app
        .stream_info
        .iter()
        .flat_map(|info| info.split(' '))
        .map(width_of)
        .max()
        .unwrap_or(0);
    let width = (longest_word as u16 + 2).max(74).min(area.width);
    let text_w = width.saturating_sub(2) as usize;
    let lines = help_lines(app, text_w);
    let popup = centered(area, width, lines.len() as u16 + 2);
    let rows = popup.height.saturating_sub(2) as usize;
    // What does not fit is cut at the bottom, and the last row says so.
    let (shown, max_scroll) = if lines.len() <= rows {
        (lines, 0)
    } else {
        let visible = rows.saturating_sub(1);
        let max_scroll = lines.len() - visible;
        let scroll = scroll.min(max_scroll);
        let below = lines.len() - scroll - visible;
        let footers = if below > 0 {
            [
                format!("↓ {below} more line(s) · ↑↓ scroll · other keys close"),
                format!("↓ {below} more · ↑↓ scroll"),
                format!("↓ {below} more"),
            ]
        } else {
            [
                "↑ scrolls back · other keys close".to_string(),
                "↑ scrolls back".to_string(),
                "↑ back".to_string(),
            ]
        };
        let footer = footers
            .iter()
            .find(|f| width_of(f) <= text_w)
            .unwrap_or(&footers[2]);
        let mut shown: Vec<Line> = lines.into_iter().skip(scroll).take(visible).collect();
        if rows > 0 {
            shown.push(Line::from(truncate(footer, text_w)).yellow());
        }
        (shown, max_scroll)
    };
    app.help_max_scroll.set(max_scroll);
    frame.render_widget(Clear, popup);
    let title = if max_scroll == 0 {
        " Keys (any key closes) "
    } else {
        " Keys (↑↓ scroll) "
    };
    let block = Block::bordered().title(title).borders(Borders::ALL);
    frame.render_widget(Paragraph::new(shown).block(block), popup);
}

fn draw_presets(
    frame: &mut Frame,
    area: Rect,
    items: &[std::path::PathBuf],
    selected: usize,
    dir: &std::path::Path,
) {
    let popup = centered(area, 48, items.len() as u16 + 2);
    frame.render_widget(Clear, popup);
    let list: Vec<ListItem> = items.iter().map(|p| ListItem::new(file_name(p))).collect();
    // Stateful, so a list longer than the screen scrolls to the selection.
    let mut state = ListState::default().with_selected(Some(selected));
    frame.render_stateful_widget(
        List::new(list)
            .highlight_style(Style::new().add_modifier(Modifier::REVERSED))
            .block(Block::bordered().title(format!(
                " Presets in {}/ (Enter opens, Esc closes) ",
                shown_path(dir)
            ))),
        popup,
        &mut state,
    );
}

/// A question in a box: its paragraphs wrapped (and counted where the
/// screen is too low for all of them).
fn draw_confirm(frame: &mut Frame, area: Rect, title: &str, paragraphs: &[String]) {
    // Wide enough for a path of a few folders on the line of the question.
    let width = 76.min(area.width);
    let lines = problem_lines(
        paragraphs,
        width.saturating_sub(2) as usize,
        area.height.saturating_sub(2) as usize,
        "",
    );
    let popup = centered(area, width, lines.len() as u16 + 2);
    frame.render_widget(Clear, popup);
    frame.render_widget(
        Paragraph::new(lines.into_iter().map(Line::from).collect::<Vec<_>>())
            .block(Block::bordered().title(title.to_string()).yellow()),
        popup,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Forces and energies carry the SI prefix their size needs: a truck's
    /// tyre forces in kN, the normalised golden car's in N.
    #[test]
    fn values_carry_the_prefix_their_size_needs() {
        assert_eq!(with_prefix(3040.4, "N"), "3.04 kN");
        assert_eq!(with_prefix(1.397, "N"), "1.40 N");
        assert_eq!(with_prefix(14876.9, "J"), "14.9 kJ");
        assert_eq!(with_prefix(0.5123, "J"), "512 mJ");
        assert_eq!(with_prefix(0.0, "W"), "0.00 W");
        assert_eq!(prefixed("m", 0.0194), ("mm".to_string(), 1e3));
        assert_eq!(prefixed("N", 80_700.0), ("kN".to_string(), 1e-3));
    }

    /// One format per axis, fit for its largest label.
    #[test]
    fn axis_labels_share_one_format() {
        assert_eq!(
            axis_labels(&[-1.22, -0.024, 1.17]),
            ["-1.22", "-0.02", "1.17"]
        );
        assert_eq!(
            axis_labels(&[-0.024, 0.001, 0.026]),
            ["-0.024", "0.001", "0.026"]
        );
        assert_eq!(axis_labels(&[27.7, 37.85, 48.0]), ["27.7", "37.9", "48.0"]);
        assert_eq!(axis_labels(&[-0.001, 250.0]), ["0", "250"]);
        assert_eq!(axis_labels(&[0.0, 0.0]), ["0", "0"]);
        assert_eq!(axis_labels(&[1e-6, 2e-6]), ["1.0e-6", "2.0e-6"]);
    }

    #[test]
    fn paths_are_cut_from_the_left_at_a_folder() {
        let p = "presets/bus-electric-rear.toml";
        assert_eq!(shorten_path(p, 40).as_deref(), Some(p));
        assert_eq!(
            shorten_path("a/presets/bus.toml", 16).as_deref(),
            Some("…/presets/bus.toml")
                .filter(|s| width_of(s) <= 16)
                .or(Some("…/bus.toml"))
        );
        assert_eq!(
            shorten_path(p, 24).as_deref(),
            Some("…/bus-electric-rear.toml")
        );
        assert_eq!(shorten_path(p, 10), None);
    }

    #[test]
    fn wrapping() {
        assert_eq!(wrap("a bb ccc", 5, "  "), vec!["a bb", "  ccc"]);
        assert_eq!(wrap("a bb ccc", 4, "  "), vec!["a bb", "  cc", "  c"]);
        assert_eq!(wrap("short", 80, ""), vec!["short"]);
        assert_eq!(wrap("", 10, ""), vec![""]);
        assert_eq!(wrap("abcdefgh", 3, ""), vec!["abc", "def", "gh"]);
        for l in wrap(
            "truck.toml:18:11: error: `vehicle.bodies.cabin.mass_kg` = -3: must be positive (> 0) (in kg)",
            30,
            "  ",
        ) {
            assert!(width_of(&l) <= 30, "{l:?}");
        }
    }

    #[test]
    fn head_words_are_whole() {
        assert_eq!(head_words("ab cd ef", 5), ("ab cd", "ef"));
        assert_eq!(head_words("ab cd", 5), ("ab cd", ""));
        assert_eq!(head_words("abcdef gh", 5), ("", "abcdef gh"));
    }

    #[test]
    fn truncation() {
        assert_eq!(truncate("abcdef", 4), "abc…");
        assert_eq!(truncate("abc", 4), "abc");
        assert_eq!(truncate_left("vehicle.dampers.cabin", 8), "…s.cabin");
        assert_eq!(truncate_left("abc", 8), "abc");
    }

    #[test]
    fn problems_show_all_or_say_how_many_more() {
        let p: Vec<String> = (1..=5)
            .map(|i| format!("f.toml:{i}:1: error: problem number {i} is here"))
            .collect();
        assert_eq!(problem_lines(&p, 80, 10, "  ").len(), 5);
        let few = problem_lines(&p, 80, 3, "  ");
        assert_eq!(few, vec![p[0].clone(), p[1].clone(), "+3 more".to_string()]);
        // Wrapped messages count by their lines.
        let narrow = problem_lines(&p, 24, 5, "  ");
        assert_eq!(narrow.len(), 4, "{narrow:?}");
        assert_eq!(narrow.last().unwrap(), "+4 more");
        assert!(narrow.iter().all(|l| width_of(l) <= 24));
    }

    /// Narrower, the middle label goes; narrower still, the last one (cut
    /// from its left by the chart: `60.0 s` → `0 s`) loses its unit, then
    /// goes.
    #[test]
    fn x_ticks_are_round_values_under_their_columns_with_both_ends() {
        let text = |l: &[(usize, String)]| l.iter().map(|(_, t)| t.clone()).collect::<Vec<_>>();
        // A 20 s run, 52 columns: every 5 s, at a quarter of the width each.
        let l = x_tick_labels(XAxis::Time, 0.0, 20.0, 52);
        assert_eq!(text(&l), ["0", "5", "10", "15", "20"]);
        let cols: Vec<usize> = l.iter().map(|(c, _)| *c).collect();
        assert_eq!(cols, [0, 13, 26, 38, 50]);
        // Narrower: fewer values, never a cut one.
        assert_eq!(
            text(&x_tick_labels(XAxis::Time, 0.0, 20.0, 20)),
            ["0", "10", "20"]
        );
        assert_eq!(text(&x_tick_labels(XAxis::Time, 0.0, 20.0, 7)), ["0", "20"]);
        assert!(x_tick_labels(XAxis::Time, 0.0, 20.0, 3).is_empty());
        // Decimals of the step, one format for all.
        assert_eq!(
            text(&x_tick_labels(XAxis::Time, 0.0, 2.5, 60)),
            ["0.0", "0.5", "1.0", "1.5", "2.0", "2.5"]
        );
        assert_eq!(
            text(&x_tick_labels(XAxis::Time, 0.0, 0.05, 60)),
            ["0.00", "0.01", "0.02", "0.03", "0.04", "0.05"]
        );
        // Too narrow for 20 s steps: the middle of a minute.
        assert_eq!(
            text(&x_tick_labels(XAxis::Time, 0.0, 60.0, 17)),
            ["0", "30", "60"]
        );
        // A run that stopped early: its end to three digits, a round
        // value next to it left out.
        assert_eq!(
            text(&x_tick_labels(XAxis::Time, 0.0, 3.417, 30)),
            ["0", "1", "2", "3.42"]
        );
        assert_eq!(
            text(&x_tick_labels(XAxis::Time, 0.0, 60.000000001, 52)),
            ["0", "10", "20", "30", "40", "50", "60"]
        );
        // Frequencies on a log axis: 1-2-5, then 1-3, then decades.
        let (lo, hi) = (0.3f64.log10(), 40f64.log10());
        assert_eq!(
            text(&x_tick_labels(XAxis::Frequency, lo, hi, 52)),
            ["0.3", "1", "2", "5", "10", "20", "40"]
        );
        assert_eq!(
            text(&x_tick_labels(XAxis::Frequency, lo, hi, 24)),
            ["0.3", "1", "3", "10", "40"]
        );
        assert_eq!(
            text(&x_tick_labels(XAxis::Frequency, lo, hi, 12)),
            ["0.3", "40"]
        );
    }

    /// Ratatui's legend box does not clear what the curves drew inside it:
    /// a short name is padded so that no curve shows beside it.
    #[test]
    fn no_curve_shows_inside_the_legend_box() {
        let names = ["a", "abcdef", "b", "c", "d", "e"];
        let curves = names
            .iter()
            .map(|n| Curve {
                name: n.to_string(),
                points: (0..=100)
                    .map(|i| (i as f64 / 100.0, i as f64 / 100.0))
                    .collect(),
                previous: false,
            })
            .collect();
        let plot = Plot {
            title: "T",
            short_title: "T",
            unit: "m",
            curves,
            x_bounds: [0.0, 1.0],
            x_axis: XAxis::Time,
            y_log: false,
        };
        let area = Rect::new(0, 0, 20, 40);
        let current: Vec<&Curve> = plot.curves.iter().collect();
        assert_eq!(
            Legend::for_chart(&current, area, &["0".into(), "1.1".into()]),
            Legend::InGraph
        );
        let mut terminal =
            ratatui::Terminal::new(ratatui::backend::TestBackend::new(20, 40)).unwrap();
        terminal.draw(|f| draw_plot(f, area, plot)).unwrap();
        let screen = super::super::buffer_text(terminal.backend().buffer());
        assert!(screen.contains("│a     │"), "{screen}");
        assert!(screen.contains("│abcdef│"), "{screen}");
    }

    /// Names too long for the border go there as initials, when those
    /// still tell the curves apart.
    #[test]
    fn a_legend_too_long_for_the_border_takes_initials() {
        let curve = |n: &str| Curve {
            name: n.to_string(),
            points: vec![(0.0, 0.0), (1.0, 1.0)],
            previous: false,
        };
        let tyres: Vec<Curve> = ["front_left", "front_right", "rear_left", "rear_right"]
            .into_iter()
            .map(curve)
            .collect();
        let refs: Vec<&Curve> = tyres.iter().collect();
        let labels = ["0".to_string(), "80.7".to_string()];
        assert_eq!(
            Legend::for_chart(&refs, Rect::new(0, 0, 60, 10), &labels),
            Legend::InBorder(tyres.iter().map(|c| c.name.clone()).collect())
        );
        assert_eq!(
            Legend::for_chart(&refs, Rect::new(0, 0, 34, 10), &labels),
            Legend::InBorder(vec!["fl".into(), "fr".into(), "rl".into(), "rr".into()])
        );
        // Initials that two curves share say nothing: no border legend.
        let alike: Vec<Curve> = ["front_left", "far_left"].into_iter().map(curve).collect();
        let refs: Vec<&Curve> = alike.iter().collect();
        assert!(!matches!(
            Legend::for_chart(&refs, Rect::new(0, 0, 20, 10), &labels),
            Legend::InBorder(_)
        ));
        assert_eq!(initials("body"), "body");
        assert_eq!(initials("rear_right_wheel"), "rrw");
    }

    #[test]
    fn mode_names_keep_their_phase() {
        assert_eq!(mode_name("pitch", 14), "pitch");
        assert_eq!(
            mode_name("front wheel hop (in phase)", 20),
            "front wheel hop (in)"
        );
        assert_eq!(
            mode_name("front wheel hop (anti-phase)", 14),
            "front … (anti)"
        );
        assert_eq!(
            mode_name("front wheel hop (in phase)", 14),
            "front wh… (in)"
        );
        assert_eq!(mode_name("cabin bounce", 8), "cabin b…");
    }

    #[test]
    fn notes_keep_the_most_important_in_their_order() {
        let note = |t: &str, keep| Note {
            line: Line::from(t.to_string()),
            keep,
        };
        let notes = [
            note("totals", KEEP_TOTALS),
            note("body", KEEP_SUMMARY),
            note("seat", KEEP_SEAT),
        ];
        let (lines, cut) = fit_notes(&notes, 2);
        let text: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        assert_eq!(
            (text, cut),
            (vec!["body".to_string(), "seat".to_string()], 1)
        );
        assert_eq!(fit_notes(&notes, 5).1, 0);
    }
}
