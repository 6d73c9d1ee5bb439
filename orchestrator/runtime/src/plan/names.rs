//! User agents' names: the grammar of a given name, the name derived from a command when
//! none is given, and the one-line label of what flies a swarm (`mine (0-7) + orca-alpha
//! (8-15)`), which the summary, `run.json`, `metrics.json` (`provenance.policy`), the report
//! and the sweep's `policy` column all show. Pure: no file is looked at.

/// The longest name.
pub const NAME_MAX: usize = 64;

/// `Ok` when `name` is a user agent's name: 1–64 ASCII letters, digits, `.`, `_`, `-`,
/// starting with a letter or digit (so that it is one word in a label, a CSV cell and a
/// sweep case key); else what is wrong.
pub fn check_name(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("it is empty".into());
    }
    if name.len() > NAME_MAX {
        return Err(format!("it is longer than {NAME_MAX} bytes"));
    }
    if !name.starts_with(|c: char| c.is_ascii_alphanumeric()) {
        return Err("it does not start with a letter or digit".into());
    }
    match name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-')))
    {
        Some(c) => Err(format!("{c:?} is not allowed")),
        None => Ok(()),
    }
}

/// Shell words that end a simple command: what follows runs something else.
const OPERATORS: &[&str] = &[";", "&", "&&", "|", "||", ">", ">>", "<", "2>", "2>&1"];

/// The words of `cmd`'s first simple command, quotes stripped, after any leading `VAR=value`
/// assignments and `exec`/`env`.
pub fn program_words(cmd: &str) -> Vec<&str> {
    let words = cmd
        .split_whitespace()
        .map(|w| w.trim_matches(|c| c == '\'' || c == '"'))
        .take_while(|w| !OPERATORS.contains(w) && !w.ends_with(';'));
    let mut out = Vec::new();
    for w in words {
        let assignment = w.split_once('=').is_some_and(|(k, _)| {
            !k.is_empty() && k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        });
        if out.is_empty() && (assignment || w == "exec" || w == "env") {
            continue;
        }
        out.push(w);
    }
    out
}

/// The last path component of `word` (`./a/b.py` → `b.py`, `{swarm}` → `swarm`).
fn file_name(word: &str) -> &str {
    let w = word.trim_matches(|c| c == '{' || c == '}');
    w.rsplit('/').find(|p| !p.is_empty()).unwrap_or(w)
}

/// The name a user agent gets when none is given: the file name of the first argument of its
/// command that looks like a file (it has a `/` or an extension: `my_policy.py`,
/// `pkg.module` of `python -m pkg.module`), else the program's file name (`my-swarm`,
/// `swarm` for `{swarm}`), with any character outside the name grammar replaced by `-`.
/// Placeholders, options and words after a shell operator are skipped.
pub fn derive_name(cmd: &str) -> String {
    let words = program_words(cmd);
    let looks_like_file = |w: &&&str| {
        !w.starts_with('-')
            && !w.starts_with('{')
            && !w.starts_with('$')
            && (w.contains('/') || w.trim_start_matches('.').contains('.'))
    };
    let pick = words
        .iter()
        .skip(1)
        .find(looks_like_file)
        .or(words.first())
        .map_or("agent", |w| file_name(w));
    let mut name: String = pick
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '-'
            }
        })
        .collect();
    name.truncate(NAME_MAX);
    if !name.starts_with(|c: char| c.is_ascii_alphanumeric()) {
        name = format!("a{name}");
        name.truncate(NAME_MAX);
    }
    name
}

/// The label of a swarm whose drone `d` is flown by `who[d]`: the one name when it flies
/// every drone, else each name with its drones, in the order of their first drone, joined by
/// ` + ` (`mine (0-7) + orca-alpha (8-15)`).
pub fn policy_label(who: &[&str]) -> String {
    let mut parts: Vec<(&str, Vec<u32>)> = Vec::new();
    for (d, name) in who.iter().enumerate() {
        match parts.iter_mut().find(|(n, _)| n == name) {
            Some((_, ds)) => ds.push(d as u32),
            None => parts.push((name, vec![d as u32])),
        }
    }
    match parts.as_slice() {
        [] => String::new(),
        [(name, _)] => (*name).to_string(),
        _ => parts
            .iter()
            .map(|(n, ds)| format!("{n} ({})", super::remote::range_text(ds)))
            .collect::<Vec<_>>()
            .join(" + "),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_the_grammar() {
        for ok in ["mine", "my_policy.py", "a-1", "0x"] {
            assert_eq!(check_name(ok), Ok(()), "{ok}");
        }
        for bad in ["", "-a", ".a", "a b", "a|b", "a:b", "a+b", "é"] {
            assert!(check_name(bad).is_err(), "{bad:?}");
        }
        assert!(check_name(&"a".repeat(65)).is_err());
    }

    #[test]
    fn a_name_is_derived_from_the_script_or_the_program() {
        let cases = [
            (
                ".venv/bin/python my_policy.py --run {run} --id {id}",
                "my_policy.py",
            ),
            ("python3 -m pkg.agent --run {run}", "pkg.agent"),
            (
                "exec '/x/target/release/my-swarm' agent --run {run} --id {id}",
                "my-swarm",
            ),
            (
                "SWARM_FIXTURE=crash exec /t/bad-agent agent --run {run}",
                "bad-agent",
            ),
            ("exec {swarm} agent --run {run} --id {id}", "swarm"),
            ("echo hi; exec {swarm} agent --run {run}", "echo"),
            ("uv run ./agents/fast.py --id {id} > /tmp/x.log", "fast.py"),
            ("./agent@v2 --fast", "agent-v2"),
            ("", "agent"),
        ];
        for (cmd, name) in cases {
            assert_eq!(derive_name(cmd), name, "{cmd}");
            assert_eq!(check_name(&derive_name(cmd)), Ok(()), "{cmd}");
        }
    }

    #[test]
    fn labels_name_each_part_of_a_mixed_swarm() {
        assert_eq!(policy_label(&["a", "a"]), "a");
        assert_eq!(policy_label(&["m", "m", "o", "o"]), "m (0-1) + o (2-3)");
        assert_eq!(policy_label(&["o", "m", "o", "m"]), "o (0,2) + m (1,3)");
    }
}
