//! Where a key sits in a TOML file, so that the loaders' errors name the file, the line and the
//! key (serde's own errors do; the checks made after deserialising need this).

use toml::de::{DeTable, DeValue};

/// A parsed TOML text with the spans of its keys and values.
pub struct TomlLines<'a> {
    text: &'a str,
    root: Option<DeTable<'a>>,
}

impl<'a> TomlLines<'a> {
    /// Parses `text`; a text that does not parse has no lines to give (serde reported it).
    pub fn new(text: &'a str) -> Self {
        TomlLines {
            text,
            root: DeTable::parse(text).ok().map(|t| t.into_inner()),
        }
    }

    fn line_at(&self, offset: usize) -> usize {
        self.text[..offset.min(self.text.len())]
            .bytes()
            .filter(|&b| b == b'\n')
            .count()
            + 1
    }

    /// The 1-based line of the value at the dotted table path `key`, whose parts may index an
    /// array from 1 (`component[2].copies`: the second `[[component]]`'s `copies`).
    pub fn line(&self, key: &str) -> Option<usize> {
        let mut table = self.root.as_ref()?;
        let mut parts = key.split('.').peekable();
        while let Some(part) = parts.next() {
            let (name, indices) = part.split_once('[').unwrap_or((part, ""));
            let (_, mut value) = table.iter().find(|(k, _)| k.get_ref().as_ref() == name)?;
            for index in indices.split('[').filter(|i| !i.is_empty()) {
                let i: usize = index.strip_suffix(']')?.parse().ok()?;
                match value.get_ref() {
                    DeValue::Array(a) => value = a.get(i.checked_sub(1)?)?,
                    _ => return None,
                }
            }
            if parts.peek().is_none() {
                return Some(self.line_at(value.span().start));
            }
            match value.get_ref() {
                DeValue::Table(t) => table = t,
                _ => return None,
            }
        }
        None
    }

    /// `key` with its line (written `line N: key` when the key is in the file, else `key`).
    pub fn key_at(&self, key: &str) -> KeyAt {
        KeyAt {
            line: self.line(key),
            key: key.to_owned(),
        }
    }

    /// The first number that is NaN or infinite (TOML allows `nan` and `inf`; no key of a
    /// scenario or system file means them), as (`line N: key`, its text).
    pub fn first_non_finite(&self) -> Option<(String, String)> {
        let root = self.root.as_ref()?;
        let mut found = None;
        self.walk_table(root, "", &mut found);
        found
    }

    fn walk_table(&self, table: &DeTable<'_>, prefix: &str, found: &mut Option<(String, String)>) {
        for (k, v) in table.iter() {
            let key = if prefix.is_empty() {
                k.get_ref().to_string()
            } else {
                format!("{prefix}.{}", k.get_ref())
            };
            self.walk_value(v.get_ref(), v.span().start, &key, found);
        }
    }

    fn walk_value(
        &self,
        value: &DeValue<'_>,
        offset: usize,
        key: &str,
        found: &mut Option<(String, String)>,
    ) {
        if found.is_some() {
            return;
        }
        match value {
            DeValue::Float(f) => {
                let finite = f.as_str().parse::<f64>().is_ok_and(f64::is_finite);
                if !finite {
                    *found = Some((
                        format!("line {}: {key}", self.line_at(offset)),
                        f.as_str().to_owned(),
                    ));
                }
            }
            DeValue::Table(t) => self.walk_table(t, key, found),
            DeValue::Array(a) => {
                for (i, item) in a.iter().enumerate() {
                    // 1-based, like the FMU variable names (`agent[1]`).
                    let key = format!("{key}[{}]", i + 1);
                    self.walk_value(item.get_ref(), item.span().start, &key, found);
                }
            }
            _ => {}
        }
    }
}

/// A key of a TOML file and its line, if the file has it: written `line N: key`, or `key`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyAt {
    /// The 1-based line, if the key is in the file (else the value is a default).
    pub line: Option<usize>,
    /// The dotted key, e.g. `experiment.step`.
    pub key: String,
}

impl KeyAt {
    /// A key that is no line's (e.g. `experiment.stop (--stop)`).
    pub fn unlined(key: impl Into<String>) -> Self {
        KeyAt {
            line: None,
            key: key.into(),
        }
    }
}

impl std::fmt::Display for KeyAt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.line {
            Some(n) => write!(f, "line {n}: {}", self.key),
            None => f.write_str(&self.key),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "name = \"x\"\n[experiment]\nstop = 1.0\n\n[flock.set]\nd = 4.0\n\
                        [[field.sources]]\ncentre = [1.0, 2.0, 3.0]\n[[field.sources]]\ncentre = [1.0, -inf, 3.0]\n";

    #[test]
    fn lines_of_nested_keys() {
        let l = TomlLines::new(TEXT);
        assert_eq!(l.line("experiment.stop"), Some(3));
        assert_eq!(l.line("flock.set.d"), Some(6));
        assert_eq!(l.line("flock.r"), None);
        assert_eq!(l.key_at("flock.r").to_string(), "flock.r");
        assert_eq!(l.key_at("flock.r").line, None);
        // Arrays (of tables too) by 1-based index.
        assert_eq!(l.line("field.sources[2].centre"), Some(10));
        // A table of an array starts at its header.
        assert_eq!(l.line("field.sources[1]"), Some(7));
        assert_eq!(l.line("field.sources[3].centre"), None);
        assert_eq!(l.line("field.sources[0].centre"), None);
        assert_eq!(
            l.key_at("field.sources[2].centre").to_string(),
            "line 10: field.sources[2].centre"
        );
    }

    #[test]
    fn the_first_non_finite_number_is_found_in_arrays_of_tables() {
        let (at, text) = TomlLines::new(TEXT).first_non_finite().unwrap();
        assert_eq!(at, "line 10: field.sources[2].centre[2]");
        assert_eq!(text, "-inf");
        assert!(
            TomlLines::new("a = 1.0\nb = [2.0]\n")
                .first_non_finite()
                .is_none()
        );
        let (at, _) = TomlLines::new("[x]\ny = nan\n").first_non_finite().unwrap();
        assert_eq!(at, "line 2: x.y");
    }
}
