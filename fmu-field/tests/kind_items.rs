//! The `kind` enumeration: its items, the Rust enum and the scenario files' names agree.

use fmu_core::Item;
use fmu_field::FieldKind;

#[test]
fn every_item_is_a_variant_with_its_number_and_its_serde_name() {
    assert_eq!(FieldKind::ITEMS.len(), 3);
    for (k, (name, _)) in FieldKind::ITEMS.iter().enumerate() {
        let value = k as i32 + 1;
        let kind = FieldKind::from_item(value).expect("an item is a variant");
        assert_eq!((kind.item(), kind.name()), (value, *name));
        // A scenario's `kind = "time_varying"` names the item (serde renames the variants).
        assert_eq!(serde_json::to_string(&kind).unwrap(), format!("\"{name}\""));
        assert_eq!(
            serde_json::from_str::<FieldKind>(&format!("\"{name}\"")).unwrap(),
            kind
        );
    }
    assert_eq!(FieldKind::from_item(0), None);
    assert_eq!(FieldKind::from_item(4), None);
}
