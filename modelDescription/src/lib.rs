//! FMI 2.0 and FMI 3.0 `modelDescription.xml` (and, for the system exporter, SSP 1.0) as typed
//! Rust.
//!
//! One set of types both writes and reads the XML (serde + quick-xml), and [`validate`] (FMI 2.0)
//! and [`validate3`] (FMI 3.0) apply the rules the standards state, naming the rule, the
//! variable and the [`section`] of the standard of each problem; what the standard does not
//! state is at most a warning ([`Severity`]).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod fmi2;
pub mod fmi3;
mod names;
pub mod ssp;
mod validate;
mod validate3;

pub use fmi2::*;
pub use names::is_structured_name;
pub use validate::{Problem, Rule, Severity, section, validate};
pub use validate3::validate as validate3;

/// Errors of reading or writing a model description.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Serialising the XML failed.
    #[error("cannot write modelDescription.xml: {0}")]
    Write(#[from] quick_xml::SeError),
    /// The XML does not parse as a model description.
    #[error("cannot read modelDescription.xml: {0}")]
    Read(#[from] quick_xml::DeError),
}

const XML_DECLARATION: &str = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";

impl ModelDescription {
    /// The XML text, indented, with the XML declaration.
    pub fn to_xml(&self) -> Result<String, Error> {
        // Written after the declaration in place: a 100,000-agent description is ~0.7 GB, too
        // much to copy once more.
        let mut xml = String::from(XML_DECLARATION);
        let mut ser = quick_xml::se::Serializer::new(&mut xml);
        ser.indent(' ', 2);
        serde::Serialize::serialize(self, ser)?;
        xml.push('\n');
        Ok(xml)
    }

    /// Parses the XML text of a model description.
    pub fn from_xml(xml: &str) -> Result<Self, Error> {
        Ok(quick_xml::de::from_str(xml)?)
    }

    /// The variable at a 1-based `ModelVariables` index, as `ModelStructure` counts them.
    pub fn variable_at(&self, index: u32) -> Option<&ScalarVariable> {
        let i = usize::try_from(index).ok()?.checked_sub(1)?;
        self.model_variables.variables.get(i)
    }
}
