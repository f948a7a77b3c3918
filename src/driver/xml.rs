//! A small XML reader for SOAP answers: elements, attributes, text, entity and character
//! references, comments, CDATA, processing instructions and the DOCTYPE-less prolog.
//!
//! Names are kept by *local name* (the part after the prefix): ONVIF devices pick their own
//! prefixes (`tt:`, `ns2:`, none) and some (ipycam) even use prefixes they never declare, so
//! matching on namespace URIs would reject answers a camera means in good faith. The driver only
//! looks up elements whose local names are unique enough in their context.

use thiserror::Error;

/// Malformed XML; `at` is the byte offset where reading stopped.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum XmlError {
    #[error("XML: {problem} at byte {at}")]
    Malformed { problem: &'static str, at: usize },
    #[error("XML: closing tag </{found}> does not match <{open}> at byte {at}")]
    Mismatch { open: String, found: String, at: usize },
}

/// One element: its local name, attributes (local names) and children; text is the concatenated
/// character data directly inside it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Element {
    pub name: String,
    pub attrs: Vec<(String, String)>,
    pub children: Vec<Element>,
    pub text: String,
}

impl Element {
    /// The first direct child with this local name.
    pub fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }

    /// Every direct child with this local name.
    pub fn children_named<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Element> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }

    /// The first element with this local name at any depth (self included), depth first.
    pub fn find(&self, name: &str) -> Option<&Element> {
        if self.name == name {
            return Some(self);
        }
        self.children.iter().find_map(|c| c.find(name))
    }

    /// Follows a path of direct children.
    pub fn path(&self, names: &[&str]) -> Option<&Element> {
        names.iter().try_fold(self, |e, n| e.child(n))
    }

    /// An attribute by local name.
    pub fn attr(&self, name: &str) -> Option<&str> {
        self.attrs.iter().find(|(k, _)| k == name).map(|(_, v)| v.as_str())
    }

    /// The text with surrounding whitespace removed.
    pub fn trimmed(&self) -> &str {
        self.text.trim()
    }
}

/// Escapes text for use in element content or a double-quoted attribute.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            _ => out.push(c),
        }
    }
    out
}

fn local(name: &str) -> &str {
    name.rsplit_once(':').map_or(name, |(_, l)| l)
}

/// Parses a whole document and returns its root element.
pub fn parse(doc: &str) -> Result<Element, XmlError> {
    let mut r = Reader { s: doc, pos: 0 };
    r.skip_misc()?;
    let root = r.element()?;
    r.skip_misc()?;
    if r.pos < r.s.len() {
        return Err(r.err("content after the root element"));
    }
    Ok(root)
}

struct Reader<'a> {
    s: &'a str,
    pos: usize,
}

impl<'a> Reader<'a> {
    fn err(&self, problem: &'static str) -> XmlError {
        XmlError::Malformed { problem, at: self.pos }
    }

    fn rest(&self) -> &'a str {
        &self.s[self.pos..]
    }

    fn skip_ws(&mut self) {
        let r = self.rest();
        self.pos += r.len() - r.trim_start().len();
    }

    /// Skips to just after `end`, failing if it never comes.
    fn skip_past(&mut self, end: &str, problem: &'static str) -> Result<&'a str, XmlError> {
        match self.rest().find(end) {
            Some(i) => {
                let skipped = &self.rest()[..i];
                self.pos += i + end.len();
                Ok(skipped)
            }
            None => Err(self.err(problem)),
        }
    }

    /// Whitespace, comments and processing instructions (the prolog and epilog).
    fn skip_misc(&mut self) -> Result<(), XmlError> {
        // A UTF-8 byte-order mark is allowed before the prolog.
        if self.pos == 0 && self.rest().starts_with('\u{feff}') {
            self.pos += '\u{feff}'.len_utf8();
        }
        loop {
            self.skip_ws();
            if self.rest().starts_with("<?") {
                self.skip_past("?>", "unterminated processing instruction")?;
            } else if self.rest().starts_with("<!--") {
                self.skip_past("-->", "unterminated comment")?;
            } else if self.rest().starts_with("<!DOCTYPE") {
                return Err(self.err("DOCTYPE is not accepted"));
            } else {
                return Ok(());
            }
        }
    }

    fn name(&mut self) -> Result<&'a str, XmlError> {
        let r = self.rest();
        let end = r
            .find(|c: char| c.is_whitespace() || matches!(c, '/' | '>' | '=' | '<'))
            .unwrap_or(r.len());
        if end == 0 {
            return Err(self.err("expected a name"));
        }
        self.pos += end;
        Ok(&r[..end])
    }

    fn element(&mut self) -> Result<Element, XmlError> {
        if !self.rest().starts_with('<') {
            return Err(self.err("expected an element"));
        }
        self.pos += 1;
        let qname = self.name()?;
        let mut el = Element { name: local(qname).to_string(), ..Element::default() };
        loop {
            self.skip_ws();
            let r = self.rest();
            if r.starts_with("/>") {
                self.pos += 2;
                return Ok(el);
            }
            if r.starts_with('>') {
                self.pos += 1;
                break;
            }
            if r.is_empty() {
                return Err(self.err("unterminated start tag"));
            }
            let key = self.name()?;
            self.skip_ws();
            if !self.rest().starts_with('=') {
                return Err(self.err("expected '=' after an attribute name"));
            }
            self.pos += 1;
            self.skip_ws();
            let quote = match self.rest().chars().next() {
                Some(q @ ('"' | '\'')) => q,
                _ => return Err(self.err("expected a quoted attribute value")),
            };
            self.pos += 1;
            let raw = self.skip_past(if quote == '"' { "\"" } else { "'" }, "unterminated attribute value")?;
            let value = unescape(raw).ok_or_else(|| self.err("bad reference in an attribute"))?;
            // Namespace declarations carry no data the driver reads.
            if key != "xmlns" && !key.starts_with("xmlns:") {
                el.attrs.push((local(key).to_string(), value));
            }
        }
        loop {
            let r = self.rest();
            if r.starts_with("</") {
                self.pos += 2;
                let found = self.name()?;
                self.skip_ws();
                if !self.rest().starts_with('>') {
                    return Err(self.err("unterminated end tag"));
                }
                self.pos += 1;
                if found != qname {
                    return Err(XmlError::Mismatch { open: qname.to_string(), found: found.to_string(), at: self.pos });
                }
                return Ok(el);
            } else if r.starts_with("<!--") {
                self.skip_past("-->", "unterminated comment")?;
            } else if r.starts_with("<![CDATA[") {
                self.pos += "<![CDATA[".len();
                let data = self.skip_past("]]>", "unterminated CDATA section")?;
                el.text.push_str(data);
            } else if r.starts_with("<?") {
                self.skip_past("?>", "unterminated processing instruction")?;
            } else if r.starts_with('<') {
                el.children.push(self.element()?);
            } else if r.is_empty() {
                return Err(self.err("document ends inside an element"));
            } else {
                let end = r.find('<').unwrap_or(r.len());
                let text = unescape(&r[..end]).ok_or_else(|| self.err("bad reference in text"))?;
                el.text.push_str(&text);
                self.pos += end;
            }
        }
    }
}

/// Replaces the five predefined entities and numeric character references; None on anything else.
fn unescape(raw: &str) -> Option<String> {
    if !raw.contains('&') {
        return Some(raw.to_string());
    }
    let mut out = String::with_capacity(raw.len());
    let mut rest = raw;
    while let Some(i) = rest.find('&') {
        out.push_str(&rest[..i]);
        let after = &rest[i + 1..];
        let semi = after.find(';')?;
        let ent = &after[..semi];
        let c = match ent {
            "amp" => '&',
            "lt" => '<',
            "gt" => '>',
            "quot" => '"',
            "apos" => '\'',
            _ if ent.starts_with("#x") || ent.starts_with("#X") => char::from_u32(u32::from_str_radix(&ent[2..], 16).ok()?)?,
            _ if ent.starts_with('#') => char::from_u32(ent[1..].parse().ok()?)?,
            _ => return None,
        };
        out.push(c);
        rest = &after[semi + 1..];
    }
    out.push_str(rest);
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_elements_by_local_name_whatever_the_prefix() {
        let doc = r#"<?xml version="1.0" encoding="UTF-8"?>
<!-- a comment -->
<env:Envelope xmlns:env="http://www.w3.org/2003/05/soap-envelope" xmlns:q='urn:x'>
  <env:Body><q:Pos q:x="0.5" y='-1e-1'/><Name>a &amp; b &#x41;&#66;<![CDATA[<raw>]]></Name></env:Body>
</env:Envelope>"#;
        let root = parse(doc).unwrap();
        assert_eq!(root.name, "Envelope");
        assert!(root.attrs.is_empty(), "xmlns declarations are dropped: {:?}", root.attrs);
        let pos = root.find("Pos").unwrap();
        assert_eq!(pos.attr("x"), Some("0.5"));
        assert_eq!(pos.attr("y"), Some("-1e-1"));
        assert_eq!(root.path(&["Body", "Name"]).unwrap().text, "a & b AB<raw>");
    }

    #[test]
    fn rejects_malformed_documents_with_the_offset() {
        assert!(matches!(parse("<a><b></a>"), Err(XmlError::Mismatch { .. })));
        assert!(matches!(parse("<a><b>"), Err(XmlError::Malformed { problem: "document ends inside an element", .. })));
        assert!(matches!(parse("<a x=1/>"), Err(XmlError::Malformed { problem: "expected a quoted attribute value", .. })));
        assert!(matches!(parse("<a>&bogus;</a>"), Err(XmlError::Malformed { problem: "bad reference in text", .. })));
        assert!(matches!(parse("<a/><b/>"), Err(XmlError::Malformed { problem: "content after the root element", .. })));
        assert!(parse("").is_err());
        assert!(parse("<!DOCTYPE x><x/>").is_err());
    }

    #[test]
    fn escape_round_trips_through_the_parser() {
        let s = "<tok & \"en\" 'x'>";
        let doc = format!("<a v=\"{}\">{}</a>", escape(s), escape(s));
        let el = parse(&doc).unwrap();
        assert_eq!(el.attr("v"), Some(s));
        assert_eq!(el.text, s);
    }
}
