//! The SI units shoal's models use, with their base-unit exponents for `UnitDefinitions`.

use model_description::BaseUnit;

/// (name, kg, m, s, rad) for every unit a model may declare.
const CATALOG: &[(&str, i32, i32, i32, i32)] = &[
    ("1", 0, 0, 0, 0),
    ("s", 0, 0, 1, 0),
    ("1/s", 0, 0, -1, 0),
    ("m", 0, 1, 0, 0),
    ("m/s", 0, 1, -1, 0),
    ("m/s2", 0, 1, -2, 0),
    ("1/m", 0, -1, 0, 0),
    ("1/m2", 0, -2, 0, 0),
    ("1/s2", 0, 0, -2, 0),
    ("m2/s2", 0, 2, -2, 0),
    ("rad", 0, 0, 0, 1),
    ("rad/s", 0, 0, -1, 1),
    ("kg", 1, 0, 0, 0),
    ("kg/m", 1, -1, 0, 0),
    ("kg.m2", 1, 2, 0, 0),
    ("N", 1, 1, -2, 0),
    ("N.m", 1, 2, -2, 0),
];

/// The base unit of a catalogued unit name.
pub fn base_unit(name: &str) -> Option<BaseUnit> {
    let &(_, kg, m, s, rad) = CATALOG.iter().find(|u| u.0 == name)?;
    let nz = |e: i32| (e != 0).then_some(e);
    Some(BaseUnit {
        kg: nz(kg),
        m: nz(m),
        s: nz(s),
        rad: nz(rad),
        ..BaseUnit::default()
    })
}

/// Whether a unit name is in the catalogue.
pub fn is_known(name: &str) -> bool {
    CATALOG.iter().any(|u| u.0 == name)
}
