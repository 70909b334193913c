//! One FMU's section of the interface page (`shoal docs`, docs/interface.md): a row per
//! variable block of its table, and its enumeration types; the page itself is
//! [`crate::interface`].

use std::fmt::Write as _;

use fmu_core::table::{Block, Kind, Table};
use fmu_core::{ExportConfig, Model};

use crate::error::{CliError, CliResult};

/// Index names of an array's axes, in order (`agent[i].x[k]`).
const AXES: [&str; 4] = ["i", "k", "l", "m"];

fn escape(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

/// The name with its indices as letters, and their ranges: `agent[i].x[k]`, `i = 1..20, k = 1..3`.
fn pattern(block: &Block) -> (String, String) {
    let mut name = String::new();
    for (axis, part) in block.pattern.split("{}").enumerate() {
        if axis > 0 {
            name.push_str(AXES.get(axis - 1).copied().unwrap_or("?"));
        }
        name.push_str(part);
    }
    let ranges: Vec<String> = block
        .shape
        .iter()
        .enumerate()
        .map(|(axis, n)| format!("{} = 1..{n}", AXES.get(axis).copied().unwrap_or("?")))
        .collect();
    (name, ranges.join(", "))
}

/// The start value: one text when every element has the same, else the list (short arrays) or
/// a pointer to the XML.
fn start(block: &Block, table: &Table) -> String {
    let all: Vec<String> = (0..block.len())
        .filter_map(|j| block.start_text(j, table))
        .collect();
    match all.first() {
        None => String::new(),
        Some(first) if all.iter().all(|s| s == first) => first.clone(),
        Some(_) if all.len() <= 6 => all.join(", "),
        Some(_) => "per element (modelDescription.xml)".into(),
    }
}

/// Appends the section of the model `M` exported with `config`.
pub(crate) fn section<M: Model>(out: &mut String, config: &ExportConfig<M>) -> CliResult<()> {
    let id = M::INFO.identifier;
    let (md, table) = fmu_core::model_description::<M>(config)
        .map_err(|source| CliError::Interface { fmu: id, source })?;
    let _ = writeln!(out, "## {id}.fmu\n");
    let _ = writeln!(
        out,
        "{}\n",
        escape(md.description.as_deref().unwrap_or_default())
    );
    let _ = writeln!(
        out,
        "| name | indices | value reference | causality | variability | type | unit | start | description |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|");
    for block in &table.blocks {
        let (name, ranges) = pattern(block);
        let (ty, unit) = match &block.kind {
            Kind::Real { unit, .. } => ("Real".to_owned(), unit.unwrap_or("")),
            Kind::Enumeration { enumeration, .. } => (
                format!("Enumeration {}", table.enumerations[*enumeration].name),
                "",
            ),
            k => (k.type_name().to_owned(), ""),
        };
        let vr = if block.len() > 1 {
            format!(
                "{}..{}",
                block.first_vr,
                block.first_vr as usize + block.len() - 1
            )
        } else {
            block.first_vr.to_string()
        };
        let _ = writeln!(
            out,
            "| `{}` | {} | {vr} | {} | {} | {} | {} | {} | {} |",
            escape(&name),
            ranges,
            block.causality,
            block.variability,
            escape(&ty),
            escape(unit),
            escape(&start(block, &table)),
            escape(&block.description),
        );
    }
    for e in &table.enumerations {
        let _ = writeln!(
            out,
            "\nEnumeration `{}`: {}\n",
            e.name,
            escape(e.description)
        );
        for (i, (item, doc)) in e.items.iter().enumerate() {
            let _ = writeln!(out, "{}. `{item}`: {}", i + 1, escape(doc));
        }
    }
    out.push('\n');
    Ok(())
}
