//! FMI 3.0 `<Annotation>` content as rust-fmi 0.8 can read it.
//!
//! The FMI 3.0 schema (fmi3Annotation.xsd) makes `<Annotation>` mixed content: text and any
//! elements a tool defines (`xs:any`, `processContents="lax"`), under `<Annotations>` of the
//! model, of a type, a unit or a variable. rust-fmi's FMI 3.0 reader (fmi-schema 0.8) takes
//! text only and refuses the whole file at the first element inside one ("unexpected token in
//! XML"), so `check` and `simulate` refused valid FMUs that fmpy runs. What rust-fmi reads is
//! therefore a copy with those elements cut out (their text around them stays); the original
//! is what everything else reads (shoal's own reader, the validator, the master's Enumeration
//! reader). Nothing of shoal uses rust-fmi's annotations.

use std::borrow::Cow;

use quick_xml::events::Event;

/// `xml` without the elements inside `<Annotation>` elements (borrowed when it has none);
/// an `xml` that does not parse is returned as it is, for rust-fmi to report.
pub fn for_rust_fmi(xml: &str) -> Cow<'_, str> {
    // (Most descriptions have no annotation at all: no second pass over them.)
    if !xml.contains("<Annotation") {
        return Cow::Borrowed(xml);
    }
    match cuts(xml) {
        Some(cuts) if !cuts.is_empty() => {
            let mut out = String::with_capacity(xml.len());
            let mut at = 0;
            for (from, to) in cuts {
                out.push_str(&xml[at..from]);
                at = to;
            }
            out.push_str(&xml[at..]);
            Cow::Owned(out)
        }
        _ => Cow::Borrowed(xml),
    }
}

/// The byte ranges of the elements that are children of an `<Annotation>`, in order.
fn cuts(xml: &str) -> Option<Vec<(usize, usize)>> {
    let mut r = quick_xml::Reader::from_str(xml);
    let mut cuts = Vec::new();
    // Depth of the open `<Annotation>` (0: none), the current depth, and where the cut that is
    // under way began.
    let (mut annotation, mut depth, mut cut) = (0usize, 0usize, None);
    loop {
        let before = usize::try_from(r.buffer_position()).ok()?;
        let event = r.read_event().ok()?;
        let after = usize::try_from(r.buffer_position()).ok()?;
        match event {
            Event::Start(e) => {
                depth += 1;
                if annotation == 0 && AsRef::<str>::as_ref(&e.name()) == "Annotation" {
                    annotation = depth;
                } else if annotation != 0 && depth == annotation + 1 {
                    cut = Some(before);
                }
            }
            Event::Empty(_) if annotation != 0 && depth == annotation => {
                cuts.push((before, after));
            }
            Event::End(_) => {
                if annotation != 0 && depth == annotation + 1 {
                    cuts.push((cut.take()?, after));
                } else if depth == annotation {
                    annotation = 0;
                }
                depth = depth.checked_sub(1)?;
            }
            Event::Eof => return Some(cuts),
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elements_inside_annotations_are_cut_and_their_text_kept() {
        let xml = r#"<m><Annotations><Annotation type="a">before <Tool v="1"><X/>inner</Tool> after<Y/></Annotation><Annotation type="b"/><Annotation type="c">plain</Annotation></Annotations><V name="x"><Annotations><Annotation type="d"><Z/></Annotation></Annotations><Dimension start="2"/></V></m>"#;
        assert_eq!(
            for_rust_fmi(xml),
            r#"<m><Annotations><Annotation type="a">before  after</Annotation><Annotation type="b"/><Annotation type="c">plain</Annotation></Annotations><V name="x"><Annotations><Annotation type="d"></Annotation></Annotations><Dimension start="2"/></V></m>"#
        );
    }

    #[test]
    fn text_only_annotations_and_broken_files_are_left_as_they_are() {
        let plain = r#"<m><Annotations><Annotation type="c">plain</Annotation></Annotations></m>"#;
        assert!(matches!(for_rust_fmi(plain), Cow::Borrowed(_)));
        let none = "<m><V/></m>";
        assert!(matches!(for_rust_fmi(none), Cow::Borrowed(_)));
        let broken = r#"<m><Annotation type="a"><X></Annotation></m>"#;
        assert_eq!(for_rust_fmi(broken), broken);
    }
}
