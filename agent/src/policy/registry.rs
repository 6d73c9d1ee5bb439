//! The policy registry: policy names mapped to the factories that build them. A binary
//! builds one ([`PolicyRegistry::builtin`], plus its own policies with
//! [`PolicyRegistry::with`]) and hands it to every role (the agent process, the in-process
//! twin, `validate`, sweep, bench), so a user's binary flies the user's policies the same way
//! it flies the built-in ones.
use std::collections::BTreeMap;
use std::fmt;
use std::sync::Arc;

use swarm_protocol::DroneMap;

use super::{
    Bvc, BvcRobust, DroneContext, FixedCompute, FixedDelay, OrcaAlpha, OrcaFull, Policy,
    PolicyError, Straight, VrOrca,
};

/// Longest accepted policy name, in bytes.
pub const POLICY_NAME_MAX_LEN: usize = 64;

/// A well-formed policy name: a lowercase ASCII letter, then lowercase letters, digits and
/// single `-` between them (`orca-alpha`, `potential-field`), at most
/// [`POLICY_NAME_MAX_LEN`] bytes. It is safe in file names, CSV cells, sweep keys and
/// `bench --policies NAME:US` specs.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct PolicyName(String);

impl PolicyName {
    /// Checks `name`; the error says what is wrong and what a name may hold.
    pub fn new(name: &str) -> Result<PolicyName, PolicyError> {
        let ill = |reason: &str| PolicyError::IllFormedName {
            name: name.to_string(),
            reason: reason.to_string(),
        };
        let bytes = name.as_bytes();
        match bytes.first() {
            None => return Err(ill("it is empty")),
            Some(b) if !b.is_ascii_lowercase() => {
                return Err(ill("it does not start with a lowercase letter"))
            }
            _ => {}
        }
        if bytes.len() > POLICY_NAME_MAX_LEN {
            return Err(ill(&format!(
                "it is longer than {POLICY_NAME_MAX_LEN} bytes"
            )));
        }
        if let Some(c) = name
            .chars()
            .find(|c| !(c.is_ascii_lowercase() || c.is_ascii_digit() || *c == '-'))
        {
            return Err(ill(&format!("it contains {c:?}")));
        }
        if name.ends_with('-') || name.contains("--") {
            return Err(ill("a '-' must sit between two letters or digits"));
        }
        Ok(PolicyName(name.to_string()))
    }

    /// The name as text.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for PolicyName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl AsRef<str> for PolicyName {
    fn as_ref(&self) -> &str {
        &self.0
    }
}

impl std::str::FromStr for PolicyName {
    type Err = PolicyError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        PolicyName::new(s)
    }
}

/// Builds one drone's policy from its context. Called once per drone per process (and again
/// for a restarted agent); it may fail (a bad `[policy.params]` value), never panic.
pub type PolicyFactory =
    Arc<dyn Fn(DroneContext) -> Result<Box<dyn Policy>, PolicyError> + Send + Sync>;

/// Policy names → factories, iterated in name order (so every list and error is stable).
#[derive(Clone, Default)]
pub struct PolicyRegistry {
    factories: BTreeMap<PolicyName, PolicyFactory>,
    /// Made by [`PolicyRegistry::builtin`] and never extended: the lean `swarm-agent`
    /// (which links only these) can fly any of its policies.
    builtin_only: bool,
}

impl fmt::Debug for PolicyRegistry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_tuple("PolicyRegistry")
            .field(&self.names())
            .finish()
    }
}

/// A built-in policy's factory (a plain function).
type BuiltinFactory = fn(DroneContext) -> Result<Box<dyn Policy>, PolicyError>;

/// Boxes a built-in policy's constructor into a factory result.
fn ok<P: Policy + 'static>(p: P) -> Result<Box<dyn Policy>, PolicyError> {
    Ok(Box::new(p))
}

impl PolicyRegistry {
    /// A registry without any policy.
    pub fn empty() -> PolicyRegistry {
        PolicyRegistry::default()
    }

    /// The policies of the `swarm` binary: `bvc`, `bvc-robust`, `fixed-compute`, `fixed-delay`,
    /// `orca-alpha`, `orca-tracked`, `orca-zero`, `straight`, `vr-orca`.
    pub fn builtin() -> PolicyRegistry {
        let builtins: [(&str, BuiltinFactory); 9] = [
            ("straight", |c| ok(Straight::new(c))),
            ("orca-alpha", |c| ok(OrcaAlpha::new(c))),
            ("vr-orca", |c| ok(VrOrca::new(c))),
            ("orca-tracked", |c| ok(OrcaFull::tracked(c))),
            ("orca-zero", |c| ok(OrcaFull::zero(c))),
            ("fixed-compute", |c| ok(FixedCompute::new(c))),
            ("fixed-delay", |c| ok(FixedDelay::new(c))),
            ("bvc", |c| ok(Bvc::new(c))),
            ("bvc-robust", |c| ok(BvcRobust::new(c)?)),
        ];
        let mut registry =
            builtins
                .into_iter()
                .fold(PolicyRegistry::empty(), |r, (name, factory)| {
                    r.with(name, factory)
                        .expect("the built-in names are well-formed and distinct")
                });
        registry.builtin_only = true;
        registry
    }

    /// This registry plus `factory` under `name`. Refuses an ill-formed name and a name
    /// already registered (a user policy cannot silently replace a built-in one).
    pub fn with<F>(mut self, name: &str, factory: F) -> Result<PolicyRegistry, PolicyError>
    where
        F: Fn(DroneContext) -> Result<Box<dyn Policy>, PolicyError> + Send + Sync + 'static,
    {
        let name = PolicyName::new(name)?;
        if self.factories.contains_key(&name) {
            return Err(PolicyError::Duplicate {
                name: name.to_string(),
            });
        }
        self.factories.insert(name, Arc::new(factory));
        self.builtin_only = false;
        Ok(self)
    }

    /// True for [`PolicyRegistry::builtin`] itself: every policy is a built-in one.
    pub fn is_builtin(&self) -> bool {
        self.builtin_only
    }

    /// The registered names, sorted.
    pub fn names(&self) -> Vec<&str> {
        self.factories.keys().map(PolicyName::as_str).collect()
    }

    /// Whether `name` is registered.
    pub fn contains(&self, name: &str) -> bool {
        self.resolve(name).is_ok()
    }

    /// The registered name equal to `name`, or [`PolicyError::Unknown`] listing the names.
    pub fn resolve(&self, name: &str) -> Result<&PolicyName, PolicyError> {
        self.factories
            .keys()
            .find(|k| k.as_str() == name)
            .ok_or_else(|| self.unknown(name))
    }

    /// The error for a name this registry does not hold.
    pub fn unknown(&self, name: &str) -> PolicyError {
        PolicyError::Unknown {
            name: name.to_string(),
            known: self.names().join(", "),
            suggestion: self.suggest(name).map(str::to_string),
        }
    }

    /// The registered name closest to `name` when `name` looks like a typo of it (at most a
    /// third of its letters changed, and at least one), for "did you mean".
    pub fn suggest(&self, name: &str) -> Option<&str> {
        self.names()
            .into_iter()
            .map(|k| (strsim::levenshtein(name, k), k))
            .filter(|(d, k)| *d <= (k.len() / 3).max(1))
            .min_by_key(|(d, _)| *d)
            .map(|(_, k)| k)
    }

    /// Builds the policy the context's scenario names, for the context's drone.
    pub fn build(&self, context: DroneContext) -> Result<Box<dyn Policy>, PolicyError> {
        let name = requested_name(&context).to_string();
        let factory = self.resolve(&name)?;
        (self.factories[factory])(context)
    }

    /// Builds the policy of every drone's map once (the maps of a scenario, in drone order)
    /// and drops them: the orchestrator's check, before any process starts, that the policy
    /// is known and accepts its `[policy.params]` (an agent that failed to build it would
    /// only end the run).
    pub fn check(&self, maps: impl IntoIterator<Item = DroneMap>) -> Result<(), PolicyError> {
        for map in maps {
            self.build(DroneContext::from_map(map))?;
        }
        Ok(())
    }
}

/// `did you mean `x`? ` for [`PolicyError::Unknown`]'s message, or nothing.
pub(super) fn did_you_mean_text(suggestion: &Option<String>) -> String {
    suggestion
        .as_deref()
        .map_or(String::new(), |s| format!("did you mean `{s}`? "))
}

/// The policy a drone's context asks for (the scenario's `[policy] name`).
fn requested_name(context: &DroneContext) -> &str {
    &context.map.policy.name
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ill_formed_names_are_refused_with_the_reason() {
        for (name, reason) in [
            ("", "empty"),
            ("Orca", "lowercase letter"),
            ("9lives", "lowercase letter"),
            ("orca alpha", "' '"),
            ("orca:5", "':'"),
            ("orca-", "'-'"),
            ("orca--alpha", "'-'"),
        ] {
            let e = PolicyName::new(name).expect_err(name).to_string();
            assert!(e.contains(reason), "{name:?}: {e}");
        }
        assert!(PolicyName::new(&"a".repeat(POLICY_NAME_MAX_LEN + 1)).is_err());
        assert_eq!(PolicyName::new("vr-orca2").unwrap().as_str(), "vr-orca2");
    }

    #[test]
    fn builtin_names_are_sorted_and_complete() {
        assert_eq!(
            PolicyRegistry::builtin().names(),
            [
                "bvc",
                "bvc-robust",
                "fixed-compute",
                "fixed-delay",
                "orca-alpha",
                "orca-tracked",
                "orca-zero",
                "straight",
                "vr-orca"
            ]
        );
    }

    #[test]
    fn only_the_untouched_builtin_registry_is_builtin() {
        assert!(PolicyRegistry::builtin().is_builtin());
        assert!(!PolicyRegistry::empty().is_builtin());
        let extended = PolicyRegistry::builtin()
            .with("mine", |c| ok(Straight::new(c)))
            .unwrap();
        assert!(
            !extended.is_builtin(),
            "a user policy needs the user's binary"
        );
    }

    #[test]
    fn a_duplicate_name_is_refused() {
        let e = PolicyRegistry::builtin()
            .with("straight", |c| ok(Straight::new(c)))
            .expect_err("straight is built in");
        assert!(matches!(e, PolicyError::Duplicate { ref name } if name == "straight"));
        assert!(e.to_string().contains("already registered"), "{e}");
        let twice = PolicyRegistry::empty()
            .with("mine", |c| ok(Straight::new(c)))
            .and_then(|r| r.with("mine", |c| ok(Straight::new(c))));
        assert!(matches!(twice, Err(PolicyError::Duplicate { .. })));
    }

    #[test]
    fn an_unknown_name_lists_the_registry_s_names() {
        let r = PolicyRegistry::builtin()
            .with("mine", |c| ok(Straight::new(c)))
            .unwrap();
        let e = r.resolve("nope").expect_err("not registered").to_string();
        assert!(e.contains("\"nope\""), "{e}");
        assert!(
            e.contains(
                "fixed-compute, fixed-delay, mine, orca-alpha, orca-tracked, orca-zero, straight, vr-orca"
            ),
            "{e}"
        );
        assert!(r.contains("mine") && !PolicyRegistry::builtin().contains("mine"));
        assert!(!e.contains("did you mean"), "{e}");
    }

    #[test]
    fn a_misspelt_name_gets_the_closest_registered_one() {
        let r = PolicyRegistry::builtin();
        let e = r.resolve("orca-alfa").expect_err("misspelt").to_string();
        assert!(
            e.starts_with(
                "unknown policy \"orca-alfa\"; did you mean `orca-alpha`? choose one of: bvc,"
            ),
            "{e}"
        );
        assert_eq!(r.suggest("vr-orka"), Some("vr-orca"));
        assert_eq!(r.suggest("straigth"), Some("straight"));
        // Too far from every name (or a name of one's own, not a typo): no guess.
        assert_eq!(r.suggest("potential-field"), None);
        assert_eq!(r.suggest("nope"), None);
    }
}
