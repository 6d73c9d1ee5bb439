//! The remote drones' token file on disk (its text and the plan are [`crate::plan::remote`]'s).
use std::path::Path;

use swarm_world::session::Token;

use crate::plan::remote::{parse_tokens, range_text, tokens_text, RemoteError};

/// Writes the token file (mode 0600: it is what makes an agent drone d's rightful one).
pub fn write_tokens(path: &Path, tokens: &[(u32, Token)]) -> Result<(), RemoteError> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let io = |source| RemoteError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)
        .map_err(io)?;
    f.write_all(tokens_text(tokens).as_bytes()).map_err(io)
}

/// The tokens of `drones` from the file at `path`.
pub fn read_tokens(path: &Path, drones: &[u32]) -> Result<Vec<(u32, Token)>, RemoteError> {
    let text = std::fs::read_to_string(path).map_err(|source| RemoteError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let all = parse_tokens(path, &text)?;
    drones
        .iter()
        .map(|&d| {
            all.iter()
                .find(|(x, _)| *x == d)
                .copied()
                .ok_or_else(|| RemoteError::NoToken {
                    path: path.to_path_buf(),
                    drone: d,
                    held: range_text(&{
                        let mut h: Vec<u32> = all.iter().map(|(x, _)| *x).collect();
                        h.sort_unstable();
                        h
                    }),
                })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::remote::TOKENS_FILE;

    #[test]
    fn the_token_file_is_private_and_names_missing_drones() {
        let t = vec![(3, [1, 2]), (4, [u64::MAX, 7])];
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join(TOKENS_FILE);
        write_tokens(&f, &t).unwrap();
        use std::os::unix::fs::PermissionsExt;
        assert_eq!(
            std::fs::metadata(&f).unwrap().permissions().mode() & 0o777,
            0o600
        );
        assert_eq!(read_tokens(&f, &[4]).unwrap(), vec![(4, [u64::MAX, 7])]);
        let e = read_tokens(&f, &[5]).unwrap_err().to_string();
        assert!(
            e.contains("no token for drone 5") && e.contains("3-4"),
            "{e}"
        );
    }
}
