//! Locating a field in RON text (for the line of a message): a small tokenizer that skips
//! comments and strings, and walks fields, list elements and tuple elements.

/// A token of RON text, by what locating a field needs: comments, strings and spaces are
/// skipped, so a key inside them is never matched.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Token<'a> {
    Open,
    Close,
    Comma,
    Colon,
    Word(&'a str),
    Text,
}

/// The tokens of `text` with their byte offsets.
pub(crate) fn tokens(text: &str) -> Vec<(usize, Token<'_>)> {
    let bytes = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    let delimiter = |b: u8| b"()[]{},:\"'".contains(&b) || b.is_ascii_whitespace();
    while i < bytes.len() {
        let b = bytes[i];
        let next = bytes.get(i + 1).copied();
        if b.is_ascii_whitespace() {
            i += 1;
        } else if b == b'/' && next == Some(b'/') {
            while i < bytes.len() && bytes[i] != b'\n' {
                i += 1;
            }
        } else if b == b'/' && next == Some(b'*') {
            // Block comments nest in RON.
            let mut depth = 0;
            while i < bytes.len() {
                if bytes[i..].starts_with(b"/*") {
                    depth += 1;
                    i += 2;
                } else if bytes[i..].starts_with(b"*/") {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if b == b'"' || b == b'\'' {
            let start = i;
            i += 1;
            while i < bytes.len() && bytes[i] != b {
                i += if bytes[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push((start, Token::Text));
        } else if b == b'r' && matches!(next, Some(b'"') | Some(b'#')) {
            let start = i;
            let hashes = bytes[i + 1..].iter().take_while(|c| **c == b'#').count();
            i += 1 + hashes;
            if bytes.get(i) == Some(&b'"') {
                let mut close = vec![b'"'];
                close.extend(std::iter::repeat_n(b'#', hashes));
                i += 1;
                while i < bytes.len() && !bytes[i..].starts_with(&close) {
                    i += 1;
                }
                i += close.len();
                out.push((start, Token::Text));
            } else {
                out.push((start, Token::Word(&text[start..i])));
            }
        } else if b"([{".contains(&b) {
            out.push((i, Token::Open));
            i += 1;
        } else if b")]}".contains(&b) {
            out.push((i, Token::Close));
            i += 1;
        } else if b == b',' {
            out.push((i, Token::Comma));
            i += 1;
        } else if b == b':' {
            out.push((i, Token::Colon));
            i += 1;
        } else {
            let start = i;
            while i < bytes.len()
                && !delimiter(bytes[i])
                && !bytes[i..].starts_with(b"//")
                && !bytes[i..].starts_with(b"/*")
            {
                i += 1;
            }
            out.push((start, Token::Word(&text[start..i])));
        }
    }
    out
}

/// Index of the opening bracket of the value that starts at token `i` (`(..)`, `[..]`,
/// `Name(..)`), if it is a compound value.
pub(crate) fn body_of(tokens: &[(usize, Token)], i: usize) -> Option<usize> {
    match tokens.get(i)?.1 {
        Token::Open => Some(i),
        Token::Word(_) if tokens.get(i + 1)?.1 == Token::Open => Some(i + 1),
        _ => None,
    }
}

/// The entries at the top level of the compound whose opening bracket is token `open`:
/// the token index where each comma-separated entry starts.
pub(crate) fn entries(tokens: &[(usize, Token)], open: usize) -> Vec<usize> {
    let mut out = Vec::new();
    let mut depth = 0;
    let mut start = Some(open + 1);
    for (k, (_, t)) in tokens.iter().enumerate().skip(open + 1) {
        if depth == 0
            && let Some(s) = start.take()
            && *t != Token::Close
        {
            out.push(s);
        }
        match t {
            Token::Open => depth += 1,
            Token::Close if depth == 0 => break,
            Token::Close => depth -= 1,
            Token::Comma if depth == 0 => start = Some(k + 1),
            _ => {}
        }
    }
    out
}

/// Line (1-based) on which a field path such as `alternatives[1].kp[0]` is written: the
/// line of its key, or of the list or tuple element it indexes. `None` when the field is not
/// in the text (it kept its default).
pub fn locate_field(text: &str, field: &str) -> Option<usize> {
    let tokens = tokens(text);
    // Skip inner attributes such as `#![enable(implicit_some)]`.
    let mut value = 0;
    while let Some((_, Token::Word(w))) = tokens.get(value)
        && w.starts_with('#')
    {
        value = close_of(&tokens, body_of(&tokens, value)?)? + 1;
    }
    let mut written = value;
    for segment in field.split('.') {
        let (name, indices) = match segment.find('[') {
            Some(b) => (&segment[..b], &segment[b..]),
            None => (segment, ""),
        };
        if !name.is_empty() {
            let open = body_of(&tokens, value)?;
            written = entries(&tokens, open).into_iter().find(|&e| {
                tokens.get(e).map(|t| t.1) == Some(Token::Word(name))
                    && tokens.get(e + 1).map(|t| t.1) == Some(Token::Colon)
            })?;
            value = written + 2;
        }
        for index in indices.split(['[', ']']).filter(|x| !x.is_empty()) {
            let k: usize = index.parse().ok()?;
            let open = body_of(&tokens, value)?;
            written = *entries(&tokens, open).get(k)?;
            value = written;
        }
    }
    let offset = tokens.get(written)?.0;
    Some(text[..offset].matches('\n').count() + 1)
}

/// Index of the bracket that closes the one at token `open`.
pub(crate) fn close_of(tokens: &[(usize, Token)], open: usize) -> Option<usize> {
    let mut depth = 0;
    for (k, (_, t)) in tokens.iter().enumerate().skip(open) {
        match t {
            Token::Open => depth += 1,
            Token::Close => {
                depth -= 1;
                if depth == 0 {
                    return Some(k);
                }
            }
            _ => {}
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locate_finds_nested_field_line() {
        let text =
            "(\n  dt: 0.001,\n  params: (\n    m: 1.0, // m: not this\n    iw: 2.0,\n  ),\n)";
        assert_eq!(locate_field(text, "params.iw"), Some(5));
        assert_eq!(locate_field(text, "dt"), Some(2));
        assert_eq!(locate_field(text, "params.kt"), None);
    }

    #[test]
    fn locate_follows_list_and_tuple_indices() {
        let text = "#![enable(implicit_some)]\n(\n  alternatives: [\n    Pid(kp: (1.0, 1.0, 1.0)),\n    Lqr(\n      r: 0.0,\n    ),\n  ],\n  initial: (attitude_deg: (\n    1.0,\n    NaN,\n    0.0)),\n)";
        assert_eq!(locate_field(text, "alternatives[1].r"), Some(6));
        assert_eq!(locate_field(text, "alternatives[1]"), Some(5));
        assert_eq!(locate_field(text, "alternatives[0].kp[0]"), Some(4));
        assert_eq!(locate_field(text, "initial.attitude_deg[1]"), Some(11));
        assert_eq!(locate_field(text, "alternatives[2]"), None);
    }

    #[test]
    fn locate_ignores_keys_in_comments_and_strings() {
        let text = "(\n  /* dt: 1.0,\n  /* nested */ dt: 2.0 */\n  name: \"dt: 3\",\n  // dt: 4\n  dt: 0.001,\n)";
        assert_eq!(locate_field(text, "dt"), Some(6));
    }
}
