//! User text quoted in messages: control characters escaped, length bounded,
//! so that a hostile or mistaken input cannot flood or drive a terminal.

/// Most characters of one quoted value (a key, a string, a literal).
pub const QUOTE_CHARS: usize = 80;

/// Most characters of a field path or file name in a message.
pub const NAME_CHARS: usize = 160;

/// Most characters of a message from the deserializer.
pub const MESSAGE_CHARS: usize = 400;

/// Whether `c` may reach a terminal raw: not a control character (C0,
/// DEL, C1), a line separator or a bidirectional override.
fn printable(c: char) -> bool {
    !(c.is_control()
        || matches!(c, '\u{2028}' | '\u{2029}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}'))
}

fn escaped(c: char) -> String {
    match c {
        '\n' => "\\n".into(),
        '\r' => "\\r".into(),
        '\t' => "\\t".into(),
        c if printable(c) => c.into(),
        c => format!("\\u{{{:x}}}", u32::from(c)),
    }
}

/// `s` escaped and cut to at most `max` characters, an ellipsis marking the cut.
pub fn clip_to(s: &str, max: usize) -> String {
    let mut out = String::new();
    let mut len = 0;
    let mut cut = None;
    for c in s.chars() {
        let piece = escaped(c);
        let n = piece.chars().count();
        if cut.is_none() && len + n > max.saturating_sub(1) {
            cut = Some(out.len());
        }
        if len + n > max {
            out.truncate(cut.expect("set before the limit"));
            out.push('…');
            return out;
        }
        out.push_str(&piece);
        len += n;
    }
    out
}

/// A quoted value: escaped, at most [`QUOTE_CHARS`] characters.
pub fn clip(s: &str) -> String {
    clip_to(s, QUOTE_CHARS)
}

/// A message that may quote user text (serde's `invalid value: string
/// "…"`): each stretch between quote marks is clipped, then the whole.
pub fn clean(message: &str) -> String {
    let mut out = String::new();
    let mut rest = message;
    while let Some(i) = rest.find(['"', '`']) {
        out.push_str(&clip(&rest[..i]));
        out.push_str(&rest[i..i + 1]);
        rest = &rest[i + 1..];
    }
    out.push_str(&clip(rest));
    clip_to(&out, MESSAGE_CHARS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_and_clips() {
        assert_eq!(clip("rigid"), "rigid");
        assert_eq!(clip("a\nb\u{1b}[31m"), "a\\nb\\u{1b}[31m");
        let long = "x".repeat(1000);
        let c = clip(&long);
        assert_eq!(c.chars().count(), QUOTE_CHARS);
        assert!(c.ends_with('…'));
        let m = clean(&format!(
            "invalid value: string \"{long}\", expected `rigid`"
        ));
        assert!(m.len() < 200 && m.ends_with("expected `rigid`"), "{m}");
        let many = "\"a".repeat(10_000);
        assert!(clean(&many).chars().count() <= MESSAGE_CHARS);
    }
}
