//! TOML settings files with `--set dotted.key=value` overrides and errors that name the key.
//!
//! Every settings type in hybridcam (scenario, site config) is a `serde` struct with
//! `#[serde(deny_unknown_fields)]`. Loading goes file → `toml::Value` → overrides applied to the
//! tree → typed struct via `serde_path_to_error`, so a typo in the file *or* in an override fails
//! with the full dotted key path (e.g. `traffic.car.rate_per_min`) and the file name, not with a
//! bare "invalid type".

use serde::de::DeserializeOwned;
use std::path::Path;

/// Why a settings file could not be turned into a typed value.
#[derive(Debug, thiserror::Error)]
pub enum SettingsError {
    /// The file could not be read.
    #[error("cannot read settings file {path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML.
    #[error("{origin}: TOML syntax error: {message}")]
    Syntax { origin: String, message: String },
    /// An override was not of the form `dotted.key=value`.
    #[error("override {set:?}: expected dotted.key=value")]
    BadOverride { set: String },
    /// An override walks through a key that holds a non-table value.
    #[error("override {set:?}: key `{key}` is not a table in {origin}")]
    NotATable { set: String, key: String, origin: String },
    /// A key is unknown, missing or has a bad value.
    #[error("{origin}: key `{key}`: {message}")]
    Key { origin: String, key: String, message: String },
}

/// Reads `path`, applies `sets` (each `dotted.key=value`) and deserialises into `T`.
pub fn load_toml<T: DeserializeOwned>(path: &Path, sets: &[String]) -> Result<T, SettingsError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| SettingsError::Read { path: path.display().to_string(), source })?;
    from_str(&text, &path.display().to_string(), sets)
}

/// As [`load_toml`] from text; `origin` names the source in errors (a file name or `"<test>"`).
pub fn from_str<T: DeserializeOwned>(
    text: &str,
    origin: &str,
    sets: &[String],
) -> Result<T, SettingsError> {
    let mut root: toml::Value = toml::from_str::<toml::Table>(text)
        .map(toml::Value::Table)
        .map_err(|e| SettingsError::Syntax {
            origin: origin.to_string(),
            message: e.message().to_string(),
        })?;
    for set in sets {
        apply_override(&mut root, set, origin)?;
    }
    let mut track = serde_path_to_error::Track::new();
    let de = serde_path_to_error::Deserializer::new(root, &mut track);
    T::deserialize(de).map_err(|e| {
        let path = track.path().to_string();
        key_error(origin, &path, &e.to_string())
    })
}

/// Builds a [`SettingsError::Key`], appending the offending field to the path for unknown
/// fields (serde reports those at the parent table).
fn key_error(origin: &str, path: &str, message: &str) -> SettingsError {
    let parent = if path == "." { String::new() } else { path.to_string() };
    let key = match field_in_message(message, "unknown field `") {
        Some(f) if parent.is_empty() => f,
        Some(f) if !parent.ends_with(&f) => format!("{parent}.{f}"),
        _ => {
            if let Some(f) = field_in_message(message, "missing field `") {
                if parent.is_empty() {
                    f
                } else {
                    format!("{parent}.{f}")
                }
            } else if parent.is_empty() {
                "<root>".to_string()
            } else {
                parent
            }
        }
    };
    SettingsError::Key { origin: origin.to_string(), key, message: message.to_string() }
}

fn field_in_message(message: &str, prefix: &str) -> Option<String> {
    let start = message.find(prefix)? + prefix.len();
    let rest = &message[start..];
    let end = rest.find('`')?;
    Some(rest[..end].to_string())
}

/// Applies one `dotted.key=value` override, creating intermediate tables as needed.
/// The value is parsed as a TOML literal (`3`, `2.5`, `true`, `[1, 2]`, `"x"`), falling back to
/// a plain string so `--set road.centre_line=solid` works without shell quoting.
fn apply_override(root: &mut toml::Value, set: &str, origin: &str) -> Result<(), SettingsError> {
    let bad = || SettingsError::BadOverride { set: set.to_string() };
    let (key, raw) = set.split_once('=').ok_or_else(bad)?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(|p| p.trim().is_empty()) {
        return Err(bad());
    }
    let value = parse_literal(raw.trim());
    let parts: Vec<&str> = key.split('.').map(str::trim).collect();
    let mut node = root;
    for (i, part) in parts.iter().enumerate() {
        let table = node.as_table_mut().ok_or_else(|| SettingsError::NotATable {
            set: set.to_string(),
            key: parts[..i].join("."),
            origin: origin.to_string(),
        })?;
        if i + 1 == parts.len() {
            table.insert(part.to_string(), value);
            return Ok(());
        }
        node = table
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    }
    Ok(())
}

fn parse_literal(raw: &str) -> toml::Value {
    let doc = format!("v = {raw}");
    match toml::from_str::<toml::Table>(&doc) {
        Ok(mut t) => t.remove("v").unwrap_or_else(|| toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        #[serde(default)]
        rate: f64,
        #[serde(default)]
        name: String,
    }
    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Outer {
        fps: f64,
        #[serde(default)]
        inner: Option<Inner>,
    }

    fn sets(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn overrides_apply_and_create_tables() {
        let o: Outer =
            from_str("fps = 25.0\n", "<t>", &sets(&["inner.rate=3.5", "inner.name=abc"])).unwrap();
        assert_eq!(o.fps, 25.0);
        assert_eq!(o.inner, Some(Inner { rate: 3.5, name: "abc".into() }));
        let o: Outer = from_str("fps = 25.0\n", "<t>", &sets(&["fps=10.0"])).unwrap();
        assert_eq!(o.fps, 10.0);
    }

    #[test]
    fn unknown_keys_are_named_with_full_path() {
        let e = from_str::<Outer>("fps = 1.0\n[inner]\nrat = 2.0\n", "f.toml", &[]).unwrap_err();
        let s = e.to_string();
        assert!(s.contains("inner.rat") && s.contains("f.toml"), "{s}");
        let e = from_str::<Outer>("fps = 1.0\n", "f.toml", &sets(&["inner.bogus=1"])).unwrap_err();
        assert!(e.to_string().contains("inner.bogus"), "{e}");
        let e = from_str::<Outer>("fps = 1.0\n", "f.toml", &sets(&["top=1"])).unwrap_err();
        assert!(e.to_string().contains("`top`"), "{e}");
    }

    #[test]
    fn bad_values_are_named() {
        let e = from_str::<Outer>("fps = 1.0\n[inner]\nrate = \"x\"\n", "f.toml", &[]).unwrap_err();
        assert!(e.to_string().contains("inner.rate"), "{e}");
        let e = from_str::<Outer>("", "f.toml", &[]).unwrap_err();
        assert!(e.to_string().contains("fps"), "{e}");
        assert!(matches!(
            from_str::<Outer>("fps=1.0", "f", &sets(&["noequals"])),
            Err(SettingsError::BadOverride { .. })
        ));
        assert!(matches!(
            from_str::<Outer>("fps=1.0", "f", &sets(&["fps.x=1"])),
            Err(SettingsError::NotATable { .. })
        ));
    }
}
