//! The `kind` enumeration: its items, the Rust enum and the scenario files' names agree.

use fmu_core::Item;
use fmu_current::CurrentKind;

#[test]
fn every_item_is_a_variant_with_its_number_and_its_serde_name() {
    assert_eq!(CurrentKind::ITEMS.len(), 2);
    for (k, (name, _)) in CurrentKind::ITEMS.iter().enumerate() {
        let value = k as i32 + 1;
        let kind = CurrentKind::from_item(value).expect("an item is a variant");
        assert_eq!((kind.item(), kind.name()), (value, *name));
        // A scenario's `kind = "tidal"` names the item (serde renames the variants).
        assert_eq!(serde_json::to_string(&kind).unwrap(), format!("\"{name}\""));
        assert_eq!(
            serde_json::from_str::<CurrentKind>(&format!("\"{name}\"")).unwrap(),
            kind
        );
    }
    assert_eq!(CurrentKind::from_item(0), None);
    assert_eq!(CurrentKind::from_item(3), None);
}
