//! Scenario errors: each names the file, the line and column (when the problem has a place
//! in the file) and what to fix.
use std::fmt;
use std::ops::Range;

/// A place in a scenario file, 1-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Location {
    /// Line, from 1.
    pub line: usize,
    /// Column in characters, from 1.
    pub col: usize,
}

impl Location {
    /// The line and column of byte `offset` in `text` (clamped to the text; never panics).
    pub fn of_offset(text: &str, offset: usize) -> Location {
        let mut end = offset.min(text.len());
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        let before = &text[..end];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let col = before[line_start..].chars().count() + 1;
        Location { line, col }
    }
}

/// Formats `origin:line:col` or just `origin`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Place {
    /// File path or another name for the text (`<builtin default>`, `<string>`).
    pub origin: String,
    /// Where in the text, if the problem has a place.
    pub location: Option<Location>,
}

impl Place {
    pub(crate) fn new(origin: &str, text: &str, span: Option<Range<usize>>) -> Place {
        Place {
            origin: origin.to_string(),
            location: span.map(|s| Location::of_offset(text, s.start)),
        }
    }
}

impl fmt::Display for Place {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.location {
            Some(l) => write!(f, "{}:{}:{}", self.origin, l.line, l.col),
            None => write!(f, "{}", self.origin),
        }
    }
}

/// Why a scenario was refused.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{path}: cannot read the scenario: {source}")]
    Read {
        /// The path given.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// Not valid TOML, an unknown key, or a value of the wrong type.
    #[error("{place}: {message}")]
    Syntax {
        /// Where.
        place: Place,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// Valid TOML that describes a scenario that cannot be flown.
    #[error("{place}: {field}: {message}")]
    Invalid {
        /// Where (the offending value, or the generator that produced it).
        place: Place,
        /// The key or item, e.g. `dt_s`, `drones.starts_m[3]`, `obstacles[5]`.
        field: String,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// A command-line value (`--agents`, `--policy`, `--seed`, `--max-ticks`, …) cannot be
    /// used: the message names the flag, never a line of the scenario file.
    #[error("{flag} {value}: {message}")]
    Flag {
        /// The flag, e.g. `--agents`.
        flag: String,
        /// The value given.
        value: String,
        /// What is wrong and how to fix it.
        message: String,
    },
}

impl ScenarioError {
    /// The place of the error, if it has one.
    pub fn place(&self) -> Option<&Place> {
        match self {
            ScenarioError::Read { .. } | ScenarioError::Flag { .. } => None,
            ScenarioError::Syntax { place, .. } | ScenarioError::Invalid { place, .. } => {
                Some(place)
            }
        }
    }
}

/// The TOML table header (`[arena]`, `[[obstacles]]`) in force at `offset`, for context in
/// messages about unknown keys.
pub(crate) fn table_at(text: &str, offset: usize) -> Option<String> {
    let mut end = offset.min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    text[..end]
        .lines()
        .rev()
        .map(|l| match l.find('#') {
            Some(i) => l[..i].trim(),
            None => l.trim(),
        })
        .find(|l| is_header(l))
        .map(str::to_string)
}

/// `[name]` or `[[name]]` (not a line of a multi-line array such as `[1.0, 2.0, 3.0],`).
fn is_header(line: &str) -> bool {
    let inner = line.trim_start_matches('[').trim_end_matches(']');
    line.starts_with('[')
        && line.ends_with(']')
        && inner
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_' || c == '"')
        && !inner.contains(',')
}

/// Turns a toml error into a [`ScenarioError::Syntax`] with line:col, and for an unknown key
/// or a value of the wrong type, the key and its table.
pub(crate) fn syntax(origin: &str, text: &str, err: &toml::de::Error) -> ScenarioError {
    let span = err.span();
    let at = span.as_ref().map(|s| s.start);
    let raw = err.message().trim();
    let message = if let Some(rest) = raw.strip_prefix("unknown field ") {
        unknown_key(text, at, rest)
    } else if raw.starts_with("invalid type: ")
        || raw.starts_with("invalid value: ")
        || raw.starts_with("invalid length ")
    {
        wrong_type(text, at, raw)
    } else if let Some(key) = raw.strip_prefix("missing field ") {
        // The error's place is the table's header (or the key of an inline table): the
        // header in force at the end of that line.
        let table = at.and_then(|at| table_at(text, line_end(text, at)));
        match table {
            Some(t) => format!("missing key {key} in {t}: add it (docs/scenario-format.md)"),
            None => format!("missing key {key}: add it (docs/scenario-format.md)"),
        }
    } else {
        raw.to_string()
    };
    ScenarioError::Syntax {
        place: Place::new(origin, text, span),
        message,
    }
}

/// serde says "unknown field `x`, expected one of `a`, `b`": name the table and the closest
/// known key too.
fn unknown_key(text: &str, at: Option<usize>, rest: &str) -> String {
    let (key, expected) = rest.split_once(", ").unwrap_or((rest, ""));
    let table = match at.and_then(|at| table_of_key(text, at)) {
        Some(t) => format!("in {t}"),
        None => "at the top level".to_string(),
    };
    let known: Vec<&str> = expected.split('`').skip(1).step_by(2).collect();
    let fix = match did_you_mean(key.trim_matches('`'), known) {
        Some(k) => format!("did you mean `{k}`? (docs/scenario-format.md)"),
        None => "check the spelling against docs/scenario-format.md".to_string(),
    };
    let expected = if expected.is_empty() {
        String::new()
    } else {
        format!(" ({expected})")
    };
    format!("unknown key {key} {table}{expected}: {fix}")
}

/// The table an unknown key at `offset` is in. A key written in a header (`[forrest]`,
/// `[drones.start_regoin]`) belongs to the header's parent, not to the table above it.
fn table_of_key(text: &str, offset: usize) -> Option<String> {
    let mut at = offset.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let line_start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    let line = text[line_start..line_end(text, at)].trim();
    let line = line.split('#').next().unwrap_or("").trim();
    if !is_header(line) {
        return table_at(text, offset);
    }
    let parent = text[line_start..at]
        .trim()
        .trim_start_matches('[')
        .trim_end_matches(|c: char| c == '.' || c.is_whitespace());
    (!parent.is_empty()).then(|| format!("[{parent}]"))
}

/// The byte offset of the end of the line holding byte `at` (a char boundary at or before
/// `at`).
fn line_end(text: &str, at: usize) -> usize {
    let mut at = at.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    text[at..].find('\n').map_or(text.len(), |i| at + i)
}

/// serde says "invalid type: string \"dense\", expected f64": name the key, and what is
/// expected in the words of the format.
fn wrong_type(text: &str, at: Option<usize>, raw: &str) -> String {
    let expected = [
        ("expected f64", "expected a number"),
        ("expected i64", "expected an integer"),
        ("expected u64", "expected an integer >= 0"),
        ("expected u32", "expected an integer >= 0"),
        ("expected a boolean", "expected true or false"),
    ]
    .iter()
    .fold(raw.to_string(), |m, (from, to)| m.replace(from, to));
    match at.and_then(|at| super::key_path::key_at(text, at)) {
        Some(key) => format!("{key}: {expected}: fix the value (docs/scenario-format.md)"),
        None => format!("{expected}: fix the value (docs/scenario-format.md)"),
    }
}

/// The known name closest to `word` when it is close enough to be a typo (at most a third of
/// its letters changed, and at least one): for "did you mean" in messages.
pub(crate) fn did_you_mean<'a>(
    word: &str,
    known: impl IntoIterator<Item = &'a str>,
) -> Option<&'a str> {
    let word = word.to_lowercase();
    known
        .into_iter()
        .map(|k| (strsim::levenshtein(&word, &k.to_lowercase()), k))
        .filter(|(d, k)| *d <= (k.chars().count() / 3).max(1))
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| k)
}
