//! How a table [`Block`] appears in FMI 3.0 (the contract of issue 13, item 1): one variable per
//! block, named by its pattern without the `[{}]` indices, addressed by the block's `first_vr`,
//! its elements in row-major order, of the FMI 3.0 type its kind maps to.

use crate::table::{Block, Kind, Table};

/// The name of the independent variable of every shoal FMI 3.0 FMU.
pub const TIME: &str = "time";

/// The value reference of [`TIME`]: the one after the table's last variable.
pub fn time_value_reference(table: &Table) -> u32 {
    table.variable_count()
}

/// The FMI 3.0 type a block is read and written as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fmi3Type {
    /// Real blocks (`fmi3Get/SetFloat64`).
    Float64,
    /// Integer blocks (`fmi3Get/SetInt32`).
    Int32,
    /// Enumeration blocks, carrying the same item numbers (`fmi3Get/SetInt64`, the type FMI 3.0
    /// transports enumerations in).
    Int64,
    /// Boolean blocks (C `bool`).
    Boolean,
    /// String blocks.
    String,
}

impl Fmi3Type {
    /// The type of a block of `kind`.
    pub fn of(kind: &Kind) -> Self {
        match kind {
            Kind::Real { .. } => Fmi3Type::Float64,
            Kind::Integer { .. } => Fmi3Type::Int32,
            Kind::Enumeration { .. } => Fmi3Type::Int64,
            Kind::Boolean { .. } => Fmi3Type::Boolean,
            Kind::String { .. } => Fmi3Type::String,
        }
    }

    /// What the FMI 3.0 functions call the type (`fmi3Get<name>`), and the variable element of
    /// modelDescription.xml except for enumerations (`Enumeration`).
    pub fn name(self) -> &'static str {
        match self {
            Fmi3Type::Float64 => "Float64",
            Fmi3Type::Int32 => "Int32",
            Fmi3Type::Int64 => "Int64",
            Fmi3Type::Boolean => "Boolean",
            Fmi3Type::String => "String",
        }
    }
}

/// The FMI 3.0 variable type of `block` as a log line names it: `Float64`, `Enumeration
/// (fmi3Get/SetInt64)`, ...
pub fn type_description(block: &Block) -> String {
    match &block.kind {
        Kind::Enumeration { .. } => "Enumeration (read and written as Int64)".into(),
        kind => Fmi3Type::of(kind).name().into(),
    }
}

/// The FMI 3.0 name of a block: its pattern with every `[{}]` removed (`agent[{}].x[{}]` ->
/// `agent.x`); scalar names are unchanged.
pub fn variable_name(block: &Block) -> String {
    block.pattern.replace("[{}]", "")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table::{Decl, Table};

    #[test]
    fn names_drop_the_index_brackets() {
        let mut t = Table::new();
        t.add(Decl::real("agent[{}].x[{}]").shape(&[4, 3]).output());
        t.add(Decl::real("period").parameter().start(1.0));
        assert_eq!(variable_name(&t.blocks[0]), "agent.x");
        assert_eq!(variable_name(&t.blocks[1]), "period");
        assert_eq!(Fmi3Type::of(&t.blocks[0].kind), Fmi3Type::Float64);
    }
}
