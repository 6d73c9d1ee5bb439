//! The zenoh session of a link: a peer that only listens (the world's host) or only
//! connects (the agents' host) to the endpoints given, with multicast and gossip scouting
//! off, so it meets no session but its counterpart's.
use crate::link::error::LinkError;

/// Where the session goes.
pub enum Endpoints<'a> {
    /// Listen here (`tcp/HOST:PORT`).
    Listen(&'a str),
    /// Connect to all of these (retried until they answer).
    Connect(&'a [String]),
}

fn set(c: &mut zenoh::Config, key: &str, json: &str) -> Result<(), LinkError> {
    c.insert_json5(key, json).map_err(|e| LinkError::Zenoh {
        what: format!("set {key} = {json}"),
        detail: e.to_string(),
    })
}

/// The session's configuration.
pub fn config(endpoints: &Endpoints<'_>) -> Result<zenoh::Config, LinkError> {
    let mut c = zenoh::Config::default();
    set(&mut c, "mode", r#""peer""#)?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", "false")?;
    let list = |eps: &[String]| -> Result<String, LinkError> {
        for e in eps {
            if !e.starts_with("tcp/") || e.contains('"') {
                return Err(LinkError::BadEndpoint {
                    endpoint: e.clone(),
                });
            }
        }
        Ok(format!(
            "[{}]",
            eps.iter()
                .map(|e| format!("\"{e}\""))
                .collect::<Vec<_>>()
                .join(",")
        ))
    };
    match endpoints {
        Endpoints::Listen(ep) => {
            set(&mut c, "listen/endpoints", &list(&[ep.to_string()])?)?;
            set(&mut c, "connect/endpoints", "[]")?;
        }
        Endpoints::Connect(eps) => {
            set(&mut c, "listen/endpoints", "[]")?;
            set(&mut c, "connect/endpoints", &list(eps)?)?;
        }
    }
    Ok(c)
}
