//! The FMI functions an FMU binary exports, read from its ELF dynamic symbol table.
//!
//! Reading the file instead of loading it (`dlopen`) runs none of the binary's code: `shoal
//! export` packs binaries without executing them, and `shoal check` lists every missing
//! function before it loads anything (and still can in a build without the importer).

use object::{Object, ObjectSymbol, SymbolKind};

/// A binary whose symbols cannot be read: unreadable, or not an ELF shared library.
#[derive(Debug, thiserror::Error)]
pub enum BinaryError {
    /// The file cannot be read.
    #[error("cannot read it: {0}")]
    Read(std::io::Error),
    /// `object` cannot parse it.
    #[error("not an ELF shared library ({0})")]
    Unreadable(object::Error),
    /// An object file of another format.
    #[error("not an ELF shared library (a {0:?} file)")]
    Format(object::BinaryFormat),
}

/// The names of `wanted` that `binary` does not export as defined, global functions; an error
/// if it is not an ELF shared library.
fn missing_functions<S: AsRef<str>>(
    binary: &[u8],
    wanted: impl IntoIterator<Item = S>,
) -> Result<Vec<String>, BinaryError> {
    let file = object::File::parse(binary).map_err(BinaryError::Unreadable)?;
    if file.format() != object::BinaryFormat::Elf {
        return Err(BinaryError::Format(file.format()));
    }
    let exported: std::collections::BTreeSet<&[u8]> = file
        .dynamic_symbols()
        .filter(|s| s.is_definition() && s.is_global() && s.kind() == SymbolKind::Text)
        .filter_map(|s| s.name_bytes().ok())
        .collect();
    Ok(wanted
        .into_iter()
        .filter(|name| !exported.contains(name.as_ref().as_bytes()))
        .map(|name| name.as_ref().to_owned())
        .collect())
}

/// The 34 FMI 2.0 Co-Simulation functions `binary` does not export as defined, global
/// functions, in the standard's order; an error if it is not an ELF shared library.
pub fn missing_fmi2_functions(binary: &[u8]) -> Result<Vec<String>, BinaryError> {
    missing_functions(
        binary,
        fmu_core::status::Func::ALL.iter().map(|f| f.c_name()),
    )
}

/// The 75 functions of `fmi3Functions.h` ([`fmu_core::Fmi3Func::ALL`]) `binary` does not
/// export, in the header's order: the FMI 3.0 contract is one binary for both standards with
/// every entry point present (Model Exchange and Scheduled Execution ones refuse).
pub fn missing_fmi3_functions(binary: &[u8]) -> Result<Vec<String>, BinaryError> {
    missing_functions(binary, fmu_core::Fmi3Func::ALL.iter().map(|f| f.c_name()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_that_is_not_elf_is_named_as_such() {
        let e = missing_fmi2_functions(b"hello").unwrap_err();
        assert!(matches!(e, BinaryError::Unreadable(_)));
        assert!(
            e.to_string().starts_with("not an ELF shared library"),
            "{e}"
        );
    }

    #[test]
    fn a_binary_without_fmi_functions_lacks_all_34() {
        // The test executable itself: an ELF file that exports no fmi2 function.
        let me = std::fs::read(std::env::current_exe().unwrap()).unwrap();
        let missing = missing_fmi2_functions(&me).unwrap();
        assert_eq!(missing.len(), 34, "{missing:?}");
        assert_eq!(missing[0], "fmi2GetTypesPlatform");
        let missing = missing_fmi3_functions(&me).unwrap();
        assert_eq!(missing.len(), 75, "{missing:?}");
        assert_eq!(missing[74], "fmi3ActivateModelPartition");
    }
}
