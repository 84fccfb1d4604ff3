//! The XML tree of the `.vtp` and `.pvd` files this module writes (and similar hand-written ones), read with
//! `quick-xml`.
//!
//! Accepted: the XML declaration and other processing instructions, comments, elements with single- or
//! double-quoted attributes, self-closing tags, text, CDATA sections, the five predefined entities and numeric
//! character references. Refused (errors that give the byte offset): DOCTYPE declarations, unknown entities, text
//! or a second element outside the root, mismatched or unclosed tags, duplicate attributes, `<` in an attribute
//! value, and nesting deeper than [`MAX_DEPTH`]. Every malformed input is an error, never a panic.

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

use crate::io::snapshot::SnapshotError;

/// Deepest element nesting accepted (the files here nest 6 deep).
pub(crate) const MAX_DEPTH: usize = 64;

/// One element of the parsed tree.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Element {
    pub name: String,
    pub attrs: Vec<(String, String)>,
    pub children: Vec<Element>,
    /// All character data directly inside this element, concatenated.
    pub text: String,
}

impl Element {
    pub fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    pub fn required_attr(&self, key: &str) -> Result<&str, SnapshotError> {
        self.attr(key).ok_or_else(|| {
            SnapshotError::Format(format!("<{}> lacks the attribute '{key}'", self.name))
        })
    }

    pub fn children_named<'s>(&'s self, name: &'s str) -> impl Iterator<Item = &'s Element> + 's {
        self.children.iter().filter(move |c| c.name == name)
    }

    /// The only child called `name`; an error if there is none or several.
    pub fn single_child(&self, name: &str) -> Result<&Element, SnapshotError> {
        let mut it = self.children.iter().filter(|c| c.name == name);
        match (it.next(), it.next()) {
            (Some(c), None) => Ok(c),
            (None, _) => Err(SnapshotError::Format(format!(
                "<{}> has no <{name}>",
                self.name
            ))),
            (Some(_), Some(_)) => Err(SnapshotError::Format(format!(
                "<{}> has several <{name}>",
                self.name
            ))),
        }
    }
}

fn err_at(pos: u64, msg: impl std::fmt::Display) -> SnapshotError {
    SnapshotError::Format(format!("XML at byte {pos}: {msg}"))
}

/// Replaces entity and character references (the tests' inverse of [`escape`]).
#[cfg(test)]
pub(crate) fn unescape(s: &str) -> Result<String, SnapshotError> {
    quick_xml::escape::unescape(s)
        .map(|c| c.into_owned())
        .map_err(|e| SnapshotError::Format(format!("XML: {e}")))
}

/// Escapes text for use inside a double-quoted attribute value (or text); line breaks and tabs as character
/// references, so that attribute values keep them.
pub(crate) fn escape(s: &str) -> String {
    quick_xml::escape::escape(s)
        .replace('\n', "&#10;")
        .replace('\r', "&#13;")
        .replace('\t', "&#9;")
}

/// An element from its start tag: name and attributes (unescaped, duplicates refused).
fn element_of(e: &BytesStart, pos: u64) -> Result<Element, SnapshotError> {
    let name = std::str::from_utf8(e.name().as_ref())
        .map_err(|x| err_at(pos, x))?
        .to_string();
    let mut el = Element {
        name,
        ..Default::default()
    };
    // XML wants whitespace between attributes (`x="1"y="2"` is malformed); quick-xml's attribute reader
    // accepts it, so the raw tag is checked here.
    let raw = e.attributes_raw();
    let mut quote: Option<u8> = None;
    for (k, &b) in raw.iter().enumerate() {
        match quote {
            Some(q) if b == q => {
                quote = None;
                if let Some(&next) = raw.get(k + 1) {
                    if !(next.is_ascii_whitespace() || next == b'/') {
                        return Err(err_at(pos, "attributes must be separated by whitespace"));
                    }
                }
            }
            Some(_) => {}
            None if b == b'"' || b == b'\'' => quote = Some(b),
            None => {}
        }
    }
    for a in e.attributes().with_checks(true) {
        let a = a.map_err(|x| err_at(pos, x))?;
        let key = std::str::from_utf8(a.key.as_ref())
            .map_err(|x| err_at(pos, x))?
            .to_string();
        if a.value.contains(&b'<') {
            return Err(err_at(pos, format!("'<' in the value of '{key}'")));
        }
        let value = a.unescape_value().map_err(|x| err_at(pos, x))?.into_owned();
        el.attrs.push((key, value));
    }
    Ok(el)
}

/// Parses a whole document and returns its root element.
pub(crate) fn parse_document(src: &str) -> Result<Element, SnapshotError> {
    let mut reader = Reader::from_str(src.strip_prefix('\u{feff}').unwrap_or(src));
    reader.config_mut().check_end_names = true;
    reader.config_mut().check_comments = true;
    let mut stack: Vec<Element> = Vec::new();
    let mut root: Option<Element> = None;
    // An element closes: into its parent, or as the root.
    let close = |el: Element, stack: &mut Vec<Element>, root: &mut Option<Element>, pos| {
        match stack.last_mut() {
            Some(parent) => parent.children.push(el),
            None if root.is_none() => *root = Some(el),
            None => return Err(err_at(pos, "a second root element")),
        }
        Ok(())
    };
    loop {
        let pos = reader.buffer_position();
        let ev = reader.read_event().map_err(|e| err_at(pos, e))?;
        let outside = stack.is_empty();
        match ev {
            Event::Start(e) => {
                if outside && root.is_some() {
                    return Err(err_at(pos, "a second root element"));
                }
                if stack.len() >= MAX_DEPTH {
                    return Err(err_at(
                        pos,
                        format!("elements nest deeper than {MAX_DEPTH}"),
                    ));
                }
                stack.push(element_of(&e, pos)?);
            }
            Event::Empty(e) => {
                let el = element_of(&e, pos)?;
                close(el, &mut stack, &mut root, pos)?;
            }
            Event::End(_) => {
                let el = stack
                    .pop()
                    .ok_or_else(|| err_at(pos, "a closing tag without its opening tag"))?;
                close(el, &mut stack, &mut root, pos)?;
            }
            Event::Text(t) => {
                let text = t.decode().map_err(|e| err_at(pos, e))?;
                match stack.last_mut() {
                    Some(el) => el.text.push_str(&text),
                    None if text.trim().is_empty() => {}
                    None => return Err(err_at(pos, "text outside the root element")),
                }
            }
            Event::CData(c) => {
                let text = c.decode().map_err(|e| err_at(pos, e))?;
                match stack.last_mut() {
                    Some(el) => el.text.push_str(&text),
                    None => return Err(err_at(pos, "CDATA outside the root element")),
                }
            }
            Event::GeneralRef(r) => {
                let Some(el) = stack.last_mut() else {
                    return Err(err_at(pos, "a reference outside the root element"));
                };
                let name = r.decode().map_err(|e| err_at(pos, e))?;
                if let Some(c) = r.resolve_char_ref().map_err(|e| err_at(pos, e))? {
                    el.text.push(c);
                } else if let Some(v) = quick_xml::escape::resolve_predefined_entity(&name) {
                    el.text.push_str(v);
                } else {
                    return Err(err_at(pos, format!("unknown entity '&{name};'")));
                }
            }
            Event::DocType(_) => {
                return Err(err_at(pos, "DOCTYPE declarations are not supported"));
            }
            Event::Decl(_) | Event::PI(_) | Event::Comment(_) => {}
            Event::Eof => break,
        }
    }
    if !stack.is_empty() {
        return Err(err_at(
            reader.buffer_position(),
            format!(
                "<{}> is not closed",
                stack.last().map_or("", |e| e.name.as_str())
            ),
        ));
    }
    root.ok_or_else(|| err_at(0, "no root element"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_small_document() {
        let doc = r#"<?xml version="1.0"?>
<!-- a comment -->
<a x="1" y='two &amp; &lt;three&gt;'>
  <b/>
  <c k = "v">text &#65;&#x42; <![CDATA[<raw>&]]></c>
  <!-- inner comment -->
</a >
"#;
        let root = parse_document(doc).unwrap();
        assert_eq!(root.name, "a");
        assert_eq!(root.attr("x"), Some("1"));
        assert_eq!(root.attr("y"), Some("two & <three>"));
        assert_eq!(root.children.len(), 2);
        assert_eq!(root.children[0].name, "b");
        let c = root.single_child("c").unwrap();
        assert_eq!(c.attr("k"), Some("v"));
        assert_eq!(c.text, "text AB <raw>&");
    }

    #[test]
    fn escape_round_trips() {
        let s = "a<b>&\"c'\n\td\r é";
        assert_eq!(unescape(&escape(s)).unwrap(), s);
        let doc = format!("<r v=\"{}\"/>", escape(s));
        assert_eq!(parse_document(&doc).unwrap().attr("v"), Some(s));
    }

    #[test]
    fn rejects_malformed_documents() {
        let bad = [
            "",
            "   ",
            "<?xml version=\"1.0\"?>",
            "<a>",
            "<a></b>",
            "<a><b></a></b>",
            "<a x=1/>",
            "<a x=\"1\" x=\"2\"/>",
            "<a x=\"1\"y=\"2\"/>",
            "<a x=\"1/>",
            "<a/><b/>",
            "text<a/>",
            "<a/>text",
            "</a>",
            "<a>&bogus;</a>",
            "<a>&#xD800;</a>",
            "<a>& </a>",
            "<!DOCTYPE a><a/>",
            "<a><!-- unterminated </a>",
            "<a><![CDATA[ unterminated </a>",
            "<a / >",
            "< a/>",
            "<a x=\"<\"/>",
        ];
        for doc in bad {
            assert!(parse_document(doc).is_err(), "accepted {doc:?}");
        }
    }

    #[test]
    fn nesting_depth_is_bounded() {
        let ok = format!("{}{}", "<a>".repeat(MAX_DEPTH), "</a>".repeat(MAX_DEPTH));
        assert!(parse_document(&ok).is_ok());
        let depth = 200_000;
        let deep = format!("{}{}", "<a>".repeat(depth), "</a>".repeat(depth));
        assert!(parse_document(&deep).is_err());
        assert!(parse_document(&"<a>".repeat(depth)).is_err());
    }
}
