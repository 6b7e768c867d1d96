//! Key bindings as data: one table drives dispatch, the help bar and the
//! help overlay, so they cannot drift apart.

use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    Up,
    Down,
    FineDown,
    FineUp,
    CoarseDown,
    CoarseUp,
    Edit,
    Reset,
    ResetAll,
    ToggleFrequency,
    Modes,
    Presets,
    SaveNew,
    SaveInPlace,
    Record,
    Help,
    Quit,
}

pub struct Binding {
    pub keys: &'static [(KeyCode, KeyModifiers)],
    /// How the keys are written in the help.
    pub label: &'static str,
    pub command: Command,
    pub help: &'static str,
    /// Short text for the one-line help bar (None: only in the overlay).
    pub bar: Option<&'static str>,
}

const NONE: KeyModifiers = KeyModifiers::NONE;
const SHIFT: KeyModifiers = KeyModifiers::SHIFT;

pub const BINDINGS: &[Binding] = &[
    Binding {
        keys: &[(KeyCode::Up, NONE), (KeyCode::Char('k'), NONE)],
        label: "↑↓",
        command: Command::Up,
        help: "select parameter",
        bar: Some("select"),
    },
    Binding {
        keys: &[(KeyCode::Down, NONE), (KeyCode::Char('j'), NONE)],
        label: "↓",
        command: Command::Down,
        help: "select next parameter",
        bar: None,
    },
    Binding {
        keys: &[(KeyCode::Left, NONE)],
        label: "←→",
        command: Command::FineDown,
        help: "−/+ 1 %",
        bar: Some("±1%"),
    },
    Binding {
        keys: &[(KeyCode::Right, NONE)],
        label: "→",
        command: Command::FineUp,
        help: "+1 %",
        bar: None,
    },
    Binding {
        keys: &[(KeyCode::Left, SHIFT), (KeyCode::Char('['), NONE)],
        label: "⇧←→ [ ]",
        command: Command::CoarseDown,
        help: "−/+ 10 %",
        bar: Some("±10%"),
    },
    Binding {
        keys: &[(KeyCode::Right, SHIFT), (KeyCode::Char(']'), NONE)],
        label: "⇧→ ]",
        command: Command::CoarseUp,
        help: "+10 %",
        bar: None,
    },
    Binding {
        keys: &[(KeyCode::Enter, NONE)],
        label: "Enter",
        command: Command::Edit,
        help: "type a value",
        bar: Some("type"),
    },
    Binding {
        keys: &[(KeyCode::Char('r'), NONE)],
        label: "r",
        command: Command::Reset,
        help: "reset to file value",
        bar: Some("reset"),
    },
    Binding {
        keys: &[(KeyCode::Char('0'), NONE)],
        label: "0",
        command: Command::ResetAll,
        help: "reset all edits",
        bar: None,
    },
    Binding {
        keys: &[(KeyCode::Tab, NONE), (KeyCode::Char('f'), NONE)],
        label: "Tab/f",
        command: Command::ToggleFrequency,
        help: "time ⇄ frequency view",
        bar: Some("freq"),
    },
    Binding {
        keys: &[(KeyCode::Char('m'), NONE)],
        label: "m",
        command: Command::Modes,
        help: "modes table",
        bar: Some("modes"),
    },
    Binding {
        keys: &[(KeyCode::Char('p'), NONE)],
        label: "p",
        command: Command::Presets,
        help: "switch preset",
        bar: Some("presets"),
    },
    Binding {
        keys: &[(KeyCode::Char('s'), NONE)],
        label: "s",
        command: Command::SaveNew,
        help: "save as NAME-tuned.toml",
        bar: Some("save"),
    },
    Binding {
        keys: &[(KeyCode::Char('S'), SHIFT), (KeyCode::Char('S'), NONE)],
        label: "S",
        command: Command::SaveInPlace,
        help: "save into the preset file (y/n)",
        bar: None,
    },
    Binding {
        keys: &[(KeyCode::Char('R'), SHIFT), (KeyCode::Char('R'), NONE)],
        label: "R",
        command: Command::Record,
        help: "record the run to .rrd",
        bar: Some("record"),
    },
    Binding {
        keys: &[(KeyCode::Char('?'), NONE), (KeyCode::Char('?'), SHIFT)],
        label: "?",
        command: Command::Help,
        help: "help",
        bar: Some("help"),
    },
    Binding {
        keys: &[
            (KeyCode::Char('q'), NONE),
            (KeyCode::Char('c'), KeyModifiers::CONTROL),
        ],
        label: "q",
        command: Command::Quit,
        help: "quit",
        bar: Some("quit"),
    },
];

/// The command bound to a key press, if any.
pub fn command_for(key: &KeyEvent) -> Option<Command> {
    BINDINGS
        .iter()
        .find(|b| {
            b.keys
                .iter()
                .any(|(code, mods)| *code == key.code && *mods == key.modifiers)
        })
        .map(|b| b.command)
}
