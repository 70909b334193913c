//! The `kind` enumeration: its items, the Rust enum and the scenario files' names agree.

use fmu_core::Item;
use fmu_reference::ReferenceKind;

#[test]
fn every_item_is_a_variant_with_its_number_and_its_serde_name() {
    assert_eq!(ReferenceKind::ITEMS.len(), 1);
    for (k, (name, _)) in ReferenceKind::ITEMS.iter().enumerate() {
        let value = k as i32 + 1;
        let kind = ReferenceKind::from_item(value).expect("an item is a variant");
        assert_eq!((kind.item(), kind.name()), (value, *name));
        // A scenario's `kind = "helix"` names the item (serde renames the variants).
        assert_eq!(serde_json::to_string(&kind).unwrap(), format!("\"{name}\""));
        assert_eq!(
            serde_json::from_str::<ReferenceKind>(&format!("\"{name}\"")).unwrap(),
            kind
        );
    }
    assert_eq!(ReferenceKind::from_item(0), None);
    assert_eq!(ReferenceKind::from_item(2), None);
}
