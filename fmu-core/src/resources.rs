//! `fmuResourceLocation` URIs and the export configuration file.

use std::path::PathBuf;

use crate::model::ResourceError;

/// The file in `resources/` that holds the model's export configuration (JSON).
pub const CONFIG_FILE: &str = "config.json";

/// Turns `file:///dir`, `file://localhost/dir` or `file:/dir` (percent-encoded) into a path.
pub fn uri_to_path(uri: &str) -> Result<PathBuf, ResourceError> {
    let rest = uri
        .strip_prefix("file://localhost/")
        .map(|r| format!("/{r}"))
        .or_else(|| uri.strip_prefix("file:///").map(|r| format!("/{r}")))
        .or_else(|| uri.strip_prefix("file:/").map(|r| format!("/{r}")))
        .ok_or_else(|| ResourceError::NotFileUri { uri: uri.into() })?;
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| ResourceError::BadEscape { uri: uri.into() })?;
            out.push(hex);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    let text = String::from_utf8(out).map_err(|_| ResourceError::NotUtf8 { uri: uri.into() })?;
    Ok(PathBuf::from(text))
}

#[cfg(test)]
mod tests {
    use super::uri_to_path;
    use std::path::PathBuf;

    use crate::model::ResourceError;

    #[test]
    fn uri_forms() {
        for (uri, path) in [
            ("file:///tmp/a/resources", "/tmp/a/resources"),
            ("file:///tmp/a%20b/resources/", "/tmp/a b/resources/"),
            ("file://localhost/x", "/x"),
            ("file:/x/y", "/x/y"),
        ] {
            assert_eq!(uri_to_path(uri).unwrap(), PathBuf::from(path), "{uri}");
        }
        assert!(matches!(
            uri_to_path("http://x"),
            Err(ResourceError::NotFileUri { uri }) if uri == "http://x"
        ));
        assert!(matches!(
            uri_to_path("file:///a%zz"),
            Err(ResourceError::BadEscape { .. })
        ));
    }
}
