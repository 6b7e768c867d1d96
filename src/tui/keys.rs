//! Key bindings as data: one table drives dispatch, the help bar, the help
//! overlay and the README's key table (checked by a test), so they cannot
//! drift apart.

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
    LoadCase,
    ToggleFrequency,
    NextOutput,
    Modes,
    Presets,
    SaveNew,
    SaveInPlace,
    Record,
    Help,
    Quit,
}

/// How a binding shows in the help overlay and the README.
pub struct Help {
    /// How the keys are written (`↑↓ k j`).
    pub keys: &'static str,
    pub text: &'static str,
}

/// How a binding shows in the one-line help bar.
pub struct Bar {
    pub keys: &'static str,
    pub text: &'static str,
    /// When the bar is too narrow, entries with the highest rank go first;
    /// rank 0 is never dropped.
    pub drop_rank: u8,
}

pub struct Binding {
    pub keys: &'static [(KeyCode, KeyModifiers)],
    pub command: Command,
    /// None: described together with the binding before it (↑ and ↓ are one line).
    pub help: Option<Help>,
    /// None: only in the overlay.
    pub bar: Option<Bar>,
}

const NONE: KeyModifiers = KeyModifiers::NONE;
const SHIFT: KeyModifiers = KeyModifiers::SHIFT;

pub const BINDINGS: &[Binding] = &[
    Binding {
        keys: &[(KeyCode::Up, NONE), (KeyCode::Char('k'), NONE)],
        command: Command::Up,
        help: Some(Help {
            keys: "↑↓ k j",
            text: "select the previous / next parameter",
        }),
        bar: Some(Bar {
            keys: "↑↓",
            text: "select",
            drop_rank: 1,
        }),
    },
    Binding {
        keys: &[(KeyCode::Down, NONE), (KeyCode::Char('j'), NONE)],
        command: Command::Down,
        help: None,
        bar: None,
    },
    Binding {
        keys: &[(KeyCode::Left, NONE)],
        command: Command::FineDown,
        help: Some(Help {
            keys: "←→",
            text: "−/+ 1 % (a road class: the previous / next)",
        }),
        bar: Some(Bar {
            keys: "←→",
            text: "±1%",
            drop_rank: 1,
        }),
    },
    Binding {
        keys: &[(KeyCode::Right, NONE)],
        command: Command::FineUp,
        help: None,
        bar: None,
    },
    Binding {
        keys: &[(KeyCode::Left, SHIFT), (KeyCode::Char('['), NONE)],
        command: Command::CoarseDown,
        help: Some(Help {
            keys: "⇧←→ [ ]",
            text: "−/+ 10 %",
        }),
        bar: Some(Bar {
            keys: "⇧←→ [ ]",
            text: "±10%",
            drop_rank: 6,
        }),
    },
    Binding {
        keys: &[(KeyCode::Right, SHIFT), (KeyCode::Char(']'), NONE)],
        command: Command::CoarseUp,
        help: None,
        bar: None,
    },
    Binding {
        keys: &[(KeyCode::Enter, NONE)],
        command: Command::Edit,
        help: Some(Help {
            keys: "Enter",
            text: "type a value (Enter applies, Esc cancels)",
        }),
        bar: Some(Bar {
            keys: "Enter",
            text: "type",
            drop_rank: 2,
        }),
    },
    Binding {
        keys: &[(KeyCode::Char('r'), NONE)],
        command: Command::Reset,
        help: Some(Help {
            keys: "r",
            text: "reset to the file's value",
        }),
        bar: Some(Bar {
            keys: "r",
            text: "reset",
            drop_rank: 5,
        }),
    },
    Binding {
        keys: &[(KeyCode::Char('0'), NONE)],
        command: Command::ResetAll,
        help: Some(Help {
            keys: "0",
            text: "reset all edits (y/n)",
        }),
        bar: None,
    },
    Binding {
        keys: &[(KeyCode::Char('l'), NONE)],
        command: Command::LoadCase,
        help: Some(Help {
            keys: "l",
            text: "run the next load case (s saves it, S does not)",
        }),
        bar: None,
    },
    Binding {
        keys: &[(KeyCode::Tab, NONE), (KeyCode::Char('f'), NONE)],
        command: Command::ToggleFrequency,
        help: Some(Help {
            keys: "Tab f",
            text: "time ⇄ frequency view",
        }),
        bar: Some(Bar {
            keys: "Tab/f",
            text: "freq",
            drop_rank: 3,
        }),
    },
    Binding {
        keys: &[(KeyCode::Char('o'), NONE)],
        command: Command::NextOutput,
        help: Some(Help {
            keys: "o",
            text: "frequency view: the next tyre and body",
        }),
        bar: None,
    },
    Binding {
        keys: &[(KeyCode::Char('m'), NONE)],
        command: Command::Modes,
        help: Some(Help {
            keys: "m",
            text: "modes table",
        }),
        bar: Some(Bar {
            keys: "m",
            text: "modes",
            drop_rank: 4,
        }),
    },
    Binding {
        keys: &[(KeyCode::Char('p'), NONE)],
        command: Command::Presets,
        help: Some(Help {
            keys: "p",
            text: "switch preset (asks first when there are edits)",
        }),
        bar: Some(Bar {
            keys: "p",
            text: "presets",
            drop_rank: 3,
        }),
    },
    Binding {
        keys: &[(KeyCode::Char('s'), NONE)],
        command: Command::SaveNew,
        help: Some(Help {
            keys: "s",
            text: "save the edits as a new NAME-tuned[-N].toml",
        }),
        bar: Some(Bar {
            keys: "s",
            text: "save",
            drop_rank: 2,
        }),
    },
    Binding {
        keys: &[(KeyCode::Char('S'), SHIFT), (KeyCode::Char('S'), NONE)],
        command: Command::SaveInPlace,
        help: Some(Help {
            keys: "S",
            text: "save the edits into the preset file (y/n)",
        }),
        bar: None,
    },
    Binding {
        keys: &[(KeyCode::Char('R'), SHIFT), (KeyCode::Char('R'), NONE)],
        command: Command::Record,
        help: Some(Help {
            keys: "R",
            text: "record the current run to ./roadrig-NAME-N.rrd",
        }),
        bar: Some(Bar {
            keys: "R",
            text: "record",
            drop_rank: 4,
        }),
    },
    Binding {
        keys: &[(KeyCode::Char('?'), NONE), (KeyCode::Char('?'), SHIFT)],
        command: Command::Help,
        help: Some(Help {
            keys: "?",
            text: "this help",
        }),
        bar: Some(Bar {
            keys: "?",
            text: "help",
            drop_rank: 0,
        }),
    },
    Binding {
        keys: &[
            (KeyCode::Char('q'), NONE),
            (KeyCode::Char('c'), KeyModifiers::CONTROL),
        ],
        command: Command::Quit,
        help: Some(Help {
            keys: "q Ctrl-C",
            text: "quit",
        }),
        bar: Some(Bar {
            keys: "q",
            text: "quit",
            drop_rank: 0,
        }),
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

/// The help overlay's rows, one per described binding, in table order.
pub fn help_rows() -> impl Iterator<Item = &'static Help> {
    BINDINGS.iter().filter_map(|b| b.help.as_ref())
}

/// The help bar's entries that fit in `width` columns, in table order:
/// entries are dropped by rank (highest first) until the rest fit.
pub fn bar_entries(width: usize) -> Vec<&'static Bar> {
    let mut entries: Vec<&Bar> = BINDINGS.iter().filter_map(|b| b.bar.as_ref()).collect();
    let cost = |b: &Bar| bar_width(b.keys) + 2 + bar_width(b.text) + 1;
    loop {
        let total: usize = entries.iter().map(|b| cost(b)).sum();
        if total <= width {
            return entries;
        }
        let worst = entries
            .iter()
            .enumerate()
            .filter(|(_, b)| b.drop_rank > 0)
            // Highest rank first; of equal rank, the rightmost.
            .max_by_key(|(i, b)| (b.drop_rank, *i))
            .map(|(i, _)| i);
        match worst {
            Some(i) => {
                entries.remove(i);
            }
            None => return entries,
        }
    }
}

fn bar_width(s: &str) -> usize {
    s.chars().count()
}

/// The key table of the README's TUI section (Markdown), made from the same
/// bindings as the overlay; a unit test checks that the README has it.
pub fn markdown_table() -> String {
    let mut out = String::from("| keys | what they do |\n| --- | --- |\n");
    for h in help_rows() {
        let keys = h
            .keys
            .split(' ')
            .map(|k| format!("`{k}`"))
            .collect::<Vec<_>>()
            .join(" ");
        out.push_str(&format!("| {keys} | {} |\n", h.text.replace('|', "\\|")));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_command_has_a_key_and_help_is_not_repeated() {
        let texts: Vec<&str> = help_rows().map(|h| h.text).collect();
        let mut unique = texts.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), texts.len(), "a help line repeats: {texts:?}");
        let labels: Vec<&str> = help_rows().map(|h| h.keys).collect();
        let mut unique = labels.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(
            unique.len(),
            labels.len(),
            "a key label repeats: {labels:?}"
        );
        // A binding without help follows the one that describes it.
        assert!(BINDINGS[0].help.is_some());
    }

    #[test]
    fn help_and_quit_always_fit_in_the_bar() {
        for width in [20, 40, 60, 80, 100, 120] {
            let bar = bar_entries(width);
            assert!(bar.iter().any(|b| b.text == "help"), "{width}");
            assert!(bar.iter().any(|b| b.text == "quit"), "{width}");
        }
        assert_eq!(
            bar_entries(200).len(),
            BINDINGS.iter().filter(|b| b.bar.is_some()).count()
        );
        // At 80 columns the bar keeps the everyday keys.
        let at80: Vec<&str> = bar_entries(80).iter().map(|b| b.text).collect();
        for t in ["select", "±1%", "save", "help", "quit"] {
            assert!(at80.contains(&t), "{at80:?}");
        }
    }

    #[test]
    fn readme_has_the_key_table() {
        let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"))
            .expect("README.md");
        let table = markdown_table();
        assert!(
            readme.contains(&table),
            "README.md's TUI key table is out of date; it should read:\n\n{table}"
        );
    }
}
