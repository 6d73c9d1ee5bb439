//! Session tokens: the orchestrator draws a fresh random 128-bit token for every process it
//! spawns (each world incarnation, each agent spawn) and hands it over only through the
//! child's stdin, one line of 32 lowercase hex digits. Not argv, not the environment: other
//! processes of the same user can read `/proc/<pid>/cmdline` and `environ`. The child first
//! makes itself non-dumpable (its `/proc/<pid>/fd`, `mem`, `environ` become unreadable and
//! ptrace is refused to other same-uid processes), then reads the line.
use std::io::{BufRead, Read};

/// A session token (128 random bits).
pub type Token = [u64; 2];

/// Why a process got no usable token.
#[derive(Debug, thiserror::Error)]
pub enum TokenError {
    /// Stdin held no token line.
    #[error("no session token on stdin: {role}s are started by swarm run ({detail})")]
    Missing {
        /// `world` or `agent`.
        role: &'static str,
        /// What was read instead.
        detail: String,
    },
}

/// A fresh token from rand's OS-seeded generator; never all zero (zero means "none").
pub fn new_token() -> Token {
    loop {
        let t: Token = [rand::random(), rand::random()];
        if t != [0, 0] {
            return t;
        }
    }
}

/// The token as its stdin line (without the newline): 32 lowercase hex digits.
pub fn format_token(t: Token) -> String {
    format!("{:016x}{:016x}", t[0], t[1])
}

/// Parses a token line (a trailing newline is allowed); None unless exactly 32 lowercase
/// hex digits that are not all zero.
pub fn parse_token(line: &str) -> Option<Token> {
    let s = line.strip_suffix('\n').unwrap_or(line);
    if s.len() != 32
        || !s
            .bytes()
            .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
    {
        return None;
    }
    let hi = u64::from_str_radix(&s[..16], 16).ok()?;
    let lo = u64::from_str_radix(&s[16..], 16).ok()?;
    (hi, lo).ne(&(0, 0)).then_some([hi, lo])
}

/// Makes this process non-dumpable: other processes of the same user can no longer read
/// its memory, descriptors or environment through /proc, nor ptrace it.
pub fn harden() {
    // SAFETY: prctl(PR_SET_DUMPABLE, 0) only changes a flag of this process.
    #[allow(unsafe_code)]
    unsafe {
        libc::prctl(libc::PR_SET_DUMPABLE, 0, 0, 0, 0);
    }
}

/// Set by the orchestrator on the `swarm` processes it spawns: its pid.
pub const PARENT_PID_ENV: &str = "SWARM_PARENT_PID";

/// Dies with the orchestrator that spawned this process (named by [`PARENT_PID_ENV`]):
/// `PR_SET_PDEATHSIG = SIGKILL`, then exits at once if that parent is already gone. The
/// orchestrator spawns its own roles without code between fork and exec (posix_spawn), so
/// the child does this itself, before anything else.
pub fn die_with_parent() {
    let Some(parent) = std::env::var(PARENT_PID_ENV)
        .ok()
        .and_then(|v| v.parse::<libc::pid_t>().ok())
    else {
        return;
    };
    // SAFETY: prctl(PR_SET_PDEATHSIG) only changes a flag of this process; getppid cannot
    // fail.
    #[allow(unsafe_code)]
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
        // The parent may have died before prctl took effect.
        if libc::getppid() != parent {
            libc::_exit(1);
        }
    }
}

/// Hardens this process, then reads its token from stdin (one line; stdin is then done).
pub fn take_token(role: &'static str) -> Result<Token, TokenError> {
    die_with_parent();
    harden();
    let missing = |detail: String| TokenError::Missing { role, detail };
    // SAFETY: isatty only inspects descriptor 0.
    #[allow(unsafe_code)]
    if unsafe { libc::isatty(0) } == 1 {
        return Err(missing("stdin is a terminal".into()));
    }
    let mut buf = Vec::with_capacity(33);
    let mut byte = [0u8; 1];
    let mut stdin = std::io::stdin().lock();
    // Byte by byte up to the newline: nothing after the line is consumed or needed.
    while buf.len() < 33 {
        match stdin.read(&mut byte) {
            Ok(0) => break,
            Ok(_) => {
                buf.push(byte[0]);
                if byte[0] == b'\n' {
                    break;
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(missing(e.to_string())),
        }
    }
    let text = String::from_utf8_lossy(&buf);
    parse_token(&text).ok_or_else(|| {
        missing(if buf.is_empty() {
            "stdin is empty".into()
        } else {
            format!("expected 32 lowercase hex digits, read {} bytes", buf.len())
        })
    })
}

/// The next line of stdin after the token (the world's arguments), at most 1 MiB.
pub fn take_line(role: &'static str) -> Result<String, TokenError> {
    let mut line = String::new();
    std::io::stdin()
        .lock()
        .take(1 << 20)
        .read_line(&mut line)
        .map_err(|e| TokenError::Missing {
            role,
            detail: e.to_string(),
        })?;
    Ok(line)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_round_trip_and_garbage_is_refused() {
        let t = new_token();
        assert_eq!(parse_token(&format!("{}\n", format_token(t))), Some(t));
        assert_eq!(parse_token(""), None);
        assert_eq!(parse_token(&"0".repeat(32)), None);
        assert_eq!(parse_token(&"A".repeat(32)), None);
        assert_eq!(parse_token(&"a".repeat(31)), None);
        assert_ne!(new_token(), new_token());
    }
}
