//! The shape limits a URDF is checked against before it reaches the XML parser, which
//! recurses once per nested element: a document nested thousands deep would overflow
//! the stack (an abort, not an error) instead of being refused.

/// The deepest element nesting accepted. A URDF needs about six levels (`robot`, `link`,
/// `visual`, `geometry`, `mesh`); extensions such as `<gazebo>` add a few.
pub const MAX_NESTING: usize = 100;

/// The largest URDF text accepted (a robot's description, not its meshes).
pub const MAX_BYTES: usize = 32 << 20;

/// Refuses text larger than [`MAX_BYTES`] or nesting elements deeper than
/// [`MAX_NESTING`], in one line naming the limit and where it was passed. Comments,
/// CDATA, processing instructions, declarations and quoted attribute values are skipped;
/// anything else malformed is left for the parser to describe.
pub fn check(text: &str) -> Result<(), String> {
    if text.len() > MAX_BYTES {
        return Err(format!(
            "the URDF is {} bytes: at most {MAX_BYTES} are accepted",
            text.len()
        ));
    }
    let bytes = text.as_bytes();
    let mut depth = 0usize;
    let mut i = 0;
    while let Some(offset) = bytes[i..].iter().position(|&b| b == b'<') {
        let start = i + offset;
        let rest = &bytes[start..];
        let skip_to = |end: &[u8]| {
            find(&bytes[start..], end).map_or(bytes.len(), |at| start + at + end.len())
        };
        i = if rest.starts_with(b"<!--") {
            skip_to(b"-->")
        } else if rest.starts_with(b"<![CDATA[") {
            skip_to(b"]]>")
        } else if rest.starts_with(b"<?") {
            skip_to(b"?>")
        } else if rest.starts_with(b"<!") {
            declaration_end(bytes, start)
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            skip_to(b">")
        } else {
            let (end, self_closing) = tag_end(bytes, start);
            if !self_closing {
                depth += 1;
                if depth > MAX_NESTING {
                    let line = 1 + bytes[..start].iter().filter(|&&b| b == b'\n').count();
                    return Err(format!(
                        "the URDF nests elements more than {MAX_NESTING} deep (line {line}): \
                         refused before parsing"
                    ));
                }
            }
            end
        };
    }
    Ok(())
}

fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack.windows(needle.len()).position(|w| w == needle)
}

/// Just past the `>` closing the start tag at `start`, and whether it ends in `/>`; a
/// `>` inside a quoted attribute value does not close it.
fn tag_end(bytes: &[u8], start: usize) -> (usize, bool) {
    let mut quote = None;
    for (at, &b) in bytes.iter().enumerate().skip(start + 1) {
        match (quote, b) {
            (Some(q), b) if b == q => quote = None,
            (Some(_), _) => {}
            (None, b'"' | b'\'') => quote = Some(b),
            (None, b'>') => return (at + 1, bytes[at - 1] == b'/'),
            (None, _) => {}
        }
    }
    (bytes.len(), false)
}

/// Just past the `>` closing a `<!DOCTYPE ...>` whose internal subset (`[...]`) may hold
/// `>` of its own.
fn declaration_end(bytes: &[u8], start: usize) -> usize {
    let mut brackets = 0usize;
    for (at, &b) in bytes.iter().enumerate().skip(start + 2) {
        match b {
            b'[' => brackets += 1,
            b']' => brackets = brackets.saturating_sub(1),
            b'>' if brackets == 0 => return at + 1,
            _ => {}
        }
    }
    bytes.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nested(depth: usize) -> String {
        format!(
            "<robot name=\"r\">{}{}</robot>",
            "<a>".repeat(depth - 1),
            "</a>".repeat(depth - 1)
        )
    }

    #[test]
    fn nesting_is_counted_to_the_limit_and_refused_beyond_it() {
        assert_eq!(check(&nested(MAX_NESTING)), Ok(()));
        let e = check(&nested(MAX_NESTING + 1)).unwrap_err();
        assert!(e.contains(&format!("more than {MAX_NESTING} deep")), "{e}");
        assert!(e.contains("line 1"), "{e}");
    }

    #[test]
    fn what_does_not_open_an_element_does_not_count() {
        let many = |unit: &str| format!("<robot>{}</robot>", unit.repeat(MAX_NESTING * 2));
        for unit in [
            "<link name=\"l\"/>",
            "<!-- <a> -->",
            "<![CDATA[<a>]]>",
            "<?pi <a> ?>",
            "<a x=\"/>\" y='>'></a>",
        ] {
            assert_eq!(check(&many(unit)), Ok(()), "{unit}");
        }
        let doctype = "<!DOCTYPE robot [<!ENTITY e \"<a>\">]>";
        assert_eq!(check(&format!("{doctype}{}", nested(MAX_NESTING))), Ok(()));
    }

    #[test]
    fn oversized_text_is_refused() {
        let big = " ".repeat(MAX_BYTES + 1);
        assert!(check(&big).unwrap_err().contains("at most"));
    }
}
