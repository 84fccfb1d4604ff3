//! A small XML tokenizer and tree builder, enough for the `.vtp` and `.pvd`
//! files this module writes (and similar hand-written ones).
//!
//! Supported: the XML declaration and other processing instructions, comments,
//! elements with single- or double-quoted attributes, self-closing tags, text,
//! CDATA sections, the five predefined entities and numeric character
//! references. Not supported (reported as errors): DOCTYPE declarations and
//! other `<!` markup, and nesting deeper than [`MAX_DEPTH`]. Parsing is
//! iterative and the depth is bounded, so no input can overflow the stack, and
//! every malformed input is an error, never a panic.

use crate::snapshot::SnapshotError;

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

fn err_at(src: &str, pos: usize, msg: &str) -> SnapshotError {
    let line = src.as_bytes()[..pos.min(src.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1;
    SnapshotError::Format(format!("XML: {msg} (line {line})"))
}

fn is_ws(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\n' | b'\r')
}

fn skip_ws(b: &[u8], mut pos: usize) -> usize {
    while pos < b.len() && is_ws(b[pos]) {
        pos += 1;
    }
    pos
}

/// End of a name starting at `pos` (equal to `pos` when there is none).
fn scan_name(b: &[u8], mut pos: usize) -> usize {
    while pos < b.len()
        && !is_ws(b[pos])
        && !matches!(
            b[pos],
            b'/' | b'>' | b'<' | b'=' | b'"' | b'\'' | b'&' | b'?' | b'!'
        )
    {
        pos += 1;
    }
    pos
}

/// Position just after the first `pat` at or after `pos`.
fn skip_past(src: &str, pos: usize, pat: &str, what: &str) -> Result<usize, SnapshotError> {
    match src[pos..].find(pat) {
        Some(i) => Ok(pos + i + pat.len()),
        None => Err(err_at(src, pos, &format!("unterminated {what}"))),
    }
}

/// Replaces entity and character references.
pub(crate) fn unescape(s: &str) -> Result<String, SnapshotError> {
    if !s.contains('&') {
        return Ok(s.to_string());
    }
    let bad = |e: &str| SnapshotError::Format(format!("XML: bad entity reference '&{e}'"));
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(amp) = rest.find('&') {
        out.push_str(&rest[..amp]);
        let after = &rest[amp + 1..];
        let semi = after.find(';').ok_or_else(|| bad(after))?;
        let ent = &after[..semi];
        let c = match ent {
            "lt" => '<',
            "gt" => '>',
            "amp" => '&',
            "quot" => '"',
            "apos" => '\'',
            _ => {
                let code = if let Some(hex) = ent.strip_prefix("#x") {
                    u32::from_str_radix(hex, 16).ok()
                } else if let Some(dec) = ent.strip_prefix('#') {
                    dec.parse::<u32>().ok()
                } else {
                    None
                };
                code.and_then(char::from_u32).ok_or_else(|| bad(ent))?
            }
        };
        out.push(c);
        rest = &after[semi + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

/// Escapes text for use inside a double-quoted attribute value (or text).
pub(crate) fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            '\t' => out.push_str("&#9;"),
            c => out.push(c),
        }
    }
    out
}

/// Parses a start tag beginning at `pos` (which holds `<`). Returns the
/// element, whether it is self-closing, and the position after the tag.
fn parse_start_tag(src: &str, pos: usize) -> Result<(Element, bool, usize), SnapshotError> {
    let b = src.as_bytes();
    let name_start = pos + 1;
    let name_end = scan_name(b, name_start);
    if name_end == name_start {
        return Err(err_at(src, pos, "missing element name"));
    }
    let mut el = Element {
        name: src[name_start..name_end].to_string(),
        ..Element::default()
    };
    let mut i = name_end;
    loop {
        let j = skip_ws(b, i);
        if j >= b.len() {
            return Err(err_at(src, pos, &format!("unterminated tag <{}", el.name)));
        }
        match b[j] {
            b'>' => return Ok((el, false, j + 1)),
            b'/' => {
                if j + 1 < b.len() && b[j + 1] == b'>' {
                    return Ok((el, true, j + 2));
                }
                return Err(err_at(src, j, "'/' not followed by '>' in a tag"));
            }
            _ => {}
        }
        if j == i {
            return Err(err_at(src, j, "expected whitespace before an attribute"));
        }
        let key_end = scan_name(b, j);
        if key_end == j {
            return Err(err_at(src, j, "invalid character in a tag"));
        }
        let key = &src[j..key_end];
        let eq = skip_ws(b, key_end);
        if eq >= b.len() || b[eq] != b'=' {
            return Err(err_at(src, eq, &format!("attribute '{key}' without '='")));
        }
        let q = skip_ws(b, eq + 1);
        if q >= b.len() || !matches!(b[q], b'"' | b'\'') {
            return Err(err_at(
                src,
                q,
                &format!("attribute '{key}' value not quoted"),
            ));
        }
        let quote = b[q];
        let close = match b[q + 1..].iter().position(|&c| c == quote) {
            Some(k) => q + 1 + k,
            None => return Err(err_at(src, q, &format!("unterminated value of '{key}'"))),
        };
        let raw = &src[q + 1..close];
        if raw.contains('<') {
            return Err(err_at(src, q, &format!("'<' in the value of '{key}'")));
        }
        if el.attr(key).is_some() {
            return Err(err_at(src, j, &format!("duplicate attribute '{key}'")));
        }
        let value = unescape(raw)?;
        el.attrs.push((key.to_string(), value));
        i = close + 1;
    }
}

/// Parses a whole document and returns its root element.
pub(crate) fn parse_document(src: &str) -> Result<Element, SnapshotError> {
    let b = src.as_bytes();
    let mut pos = if src.starts_with('\u{feff}') { 3 } else { 0 };
    let mut stack: Vec<Element> = Vec::new();
    let mut root: Option<Element> = None;

    loop {
        if stack.is_empty() {
            // Before or after the root element: only markup and whitespace.
            pos = skip_ws(b, pos);
            if pos >= b.len() {
                break;
            }
            let rest = &src[pos..];
            if !rest.starts_with('<') {
                return Err(err_at(src, pos, "text outside the root element"));
            }
            if rest.starts_with("<?") {
                pos = skip_past(src, pos + 2, "?>", "processing instruction")?;
            } else if rest.starts_with("<!--") {
                pos = skip_past(src, pos + 4, "-->", "comment")?;
            } else if rest.starts_with("<!") {
                return Err(err_at(
                    src,
                    pos,
                    "DOCTYPE and '<!' declarations are not supported",
                ));
            } else if root.is_some() {
                return Err(err_at(src, pos, "a second root element"));
            } else if rest.starts_with("</") {
                return Err(err_at(src, pos, "end tag before any start tag"));
            } else {
                let (el, self_closing, next) = parse_start_tag(src, pos)?;
                pos = next;
                if self_closing {
                    root = Some(el);
                } else {
                    stack.push(el);
                }
            }
            continue;
        }

        let lt = match b[pos..].iter().position(|&c| c == b'<') {
            Some(k) => pos + k,
            None => {
                let open = stack.last().map(|e| e.name.as_str()).unwrap_or("");
                return Err(err_at(
                    src,
                    b.len(),
                    &format!("unexpected end of file inside <{open}>"),
                ));
            }
        };
        if lt > pos {
            let text = unescape(&src[pos..lt])?;
            if let Some(top) = stack.last_mut() {
                top.text.push_str(&text);
            }
        }
        pos = lt;
        let rest = &src[pos..];
        if rest.starts_with("</") {
            let name_end = scan_name(b, pos + 2);
            let name = &src[pos + 2..name_end];
            let gt = skip_ws(b, name_end);
            if gt >= b.len() || b[gt] != b'>' {
                return Err(err_at(src, pos, "malformed end tag"));
            }
            let el = stack.pop().unwrap_or_default();
            if el.name != name {
                return Err(err_at(
                    src,
                    pos,
                    &format!("end tag </{name}> does not match <{}>", el.name),
                ));
            }
            pos = gt + 1;
            match stack.last_mut() {
                Some(parent) => parent.children.push(el),
                None => root = Some(el),
            }
        } else if rest.starts_with("<!--") {
            pos = skip_past(src, pos + 4, "-->", "comment")?;
        } else if rest.starts_with("<![CDATA[") {
            let start = pos + 9;
            let end = skip_past(src, start, "]]>", "CDATA section")?;
            if let Some(top) = stack.last_mut() {
                top.text.push_str(&src[start..end - 3]);
            }
            pos = end;
        } else if rest.starts_with("<?") {
            pos = skip_past(src, pos + 2, "?>", "processing instruction")?;
        } else if rest.starts_with("<!") {
            return Err(err_at(src, pos, "unsupported '<!' markup"));
        } else {
            let (el, self_closing, next) = parse_start_tag(src, pos)?;
            pos = next;
            if self_closing {
                if let Some(top) = stack.last_mut() {
                    top.children.push(el);
                }
            } else {
                if stack.len() >= MAX_DEPTH {
                    return Err(err_at(src, pos, "elements nested too deeply"));
                }
                stack.push(el);
            }
        }
    }
    root.ok_or_else(|| err_at(src, b.len(), "no root element"))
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
