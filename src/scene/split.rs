//! Scenes with many explicit spheres, parsed one `[[particles]]` block at a time.
//!
//! The `toml` crate lexes a whole document into one token vector before it builds the table:
//! a peer case of 81,600 spheres (24 MB of text) took 500 MB to parse, three times what the run
//! itself needs. [`split`] cuts the text into the head (everything but the top-level
//! `[[particles]]` blocks, their lines left blank so that line numbers stay) and the blocks;
//! each is then parsed on its own ([`super::Scene::from_toml`]), so the parse costs the size
//! of one block. It follows TOML's lexical rules (strings of the four kinds, comments, arrays
//! and inline tables spanning lines), so a `[` inside a value never starts a block. Anything it
//! does not handle exactly (a header that names `particles` otherwise than `[[particles]]`)
//! makes it decline, and the whole text is parsed as one document.

/// A `[[particles]]` block: the line of its header (0-based) and the text of its body (the
/// lines after the header, up to the next header).
pub(super) struct Block<'a> {
    pub line: usize,
    pub body: &'a str,
}

/// The head (the text with every top-level `[[particles]]` block blanked, one newline per
/// line) and the blocks, in order; `None` when the text has no such block or a header this
/// splitter does not take apart (then parse the whole text).
pub(super) fn split(text: &str) -> Option<(String, Vec<Block<'_>>)> {
    let mut head = String::new();
    let mut blocks: Vec<Block> = Vec::new();
    let mut lex = Lexer::default();
    // Byte offset where the current block's body starts, when inside one.
    let mut body_start: Option<(usize, usize)> = None;
    let mut offset = 0;
    for (n, line) in text.split_inclusive('\n').enumerate() {
        let at_header = lex.at_top() && line.trim_start().starts_with('[');
        if at_header {
            let name = header_name(line)?;
            if let Some((line0, start)) = body_start.take() {
                blocks.push(Block { line: line0, body: &text[start..offset] });
            }
            match name {
                Header::Particles => body_start = Some((n, offset + line.len())),
                Header::Other(name) if name.trim_matches(|c| c == '"' || c == '\'').starts_with("particles") => {
                    return None
                }
                Header::Other(_) => {}
            }
        } else {
            lex.scan(line);
        }
        if body_start.is_some() {
            head.push('\n');
        } else {
            head.push_str(line);
        }
        offset += line.len();
    }
    if let Some((line0, start)) = body_start {
        blocks.push(Block { line: line0, body: &text[start..] });
    }
    if blocks.is_empty() || !lex.at_top() {
        return None;
    }
    Some((head, blocks))
}

enum Header<'a> {
    Particles,
    Other(&'a str),
}

/// The name in a header line `[name]` or `[[name]]` (trailing comment allowed); `None` for a
/// line this splitter does not read as a header (the caller then declines).
fn header_name(line: &str) -> Option<Header<'_>> {
    let t = line.trim();
    let (inner, rest) = if let Some(s) = t.strip_prefix("[[") {
        let end = s.find("]]")?;
        (&s[..end], &s[end + 2..])
    } else {
        let s = &t[1..];
        let end = s.find(']')?;
        (&s[..end], &s[end + 1..])
    };
    let rest = rest.trim_start();
    if !(rest.is_empty() || rest.starts_with('#')) || inner.contains(['"', '\'', '[']) && inner.contains("particles") {
        return None;
    }
    let name = inner.trim();
    if t.starts_with("[[") && name == "particles" {
        Some(Header::Particles)
    } else {
        Some(Header::Other(name))
    }
}

/// Where the lexer is between lines: inside a multi-line string, or inside arrays and inline
/// tables (their depth).
#[derive(Default)]
struct Lexer {
    /// Inside `"""` (`Some(true)`) or `'''` (`Some(false)`).
    multiline: Option<bool>,
    depth: usize,
}

impl Lexer {
    /// At the top level of the document: a line starting with `[` is a table header.
    fn at_top(&self) -> bool {
        self.multiline.is_none() && self.depth == 0
    }

    /// Follow one line (a header line is not scanned).
    fn scan(&mut self, line: &str) {
        let b = line.as_bytes();
        let mut k = 0;
        while k < b.len() {
            if let Some(basic) = self.multiline {
                let (q, esc) = if basic { (b"\"\"\"", true) } else { (b"'''", false) };
                if esc && b[k] == b'\\' {
                    k += 2;
                    continue;
                }
                if b[k..].starts_with(q) {
                    // A closing delimiter may carry up to two more quotes of its kind.
                    k += 3;
                    while k < b.len() && b[k] == q[0] {
                        k += 1;
                    }
                    self.multiline = None;
                } else {
                    k += 1;
                }
                continue;
            }
            match b[k] {
                b'#' => return,
                b'"' | b'\'' => {
                    let q = b[k];
                    if b[k..].starts_with(&[q, q, q]) {
                        self.multiline = Some(q == b'"');
                        k += 3;
                        continue;
                    }
                    // A one-line string: to its closing quote.
                    k += 1;
                    while k < b.len() && b[k] != q && b[k] != b'\n' {
                        if q == b'"' && b[k] == b'\\' {
                            k += 1;
                        }
                        k += 1;
                    }
                    k += 1;
                }
                b'[' | b'{' => {
                    self.depth += 1;
                    k += 1;
                }
                b']' | b'}' => {
                    self.depth = self.depth.saturating_sub(1);
                    k += 1;
                }
                _ => k += 1,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_and_head() {
        let text = "name = \"a\"\n[[particles]]\nmaterial = \"x\"\n\n[time]\nstep = 1e-5\n[[particles]] # two\nmaterial = \"y\"\n";
        let (head, blocks) = split(text).unwrap();
        assert_eq!(head, "name = \"a\"\n\n\n\n[time]\nstep = 1e-5\n\n\n");
        assert_eq!(blocks.len(), 2);
        assert_eq!((blocks[0].line, blocks[0].body), (1, "material = \"x\"\n\n"));
        assert_eq!((blocks[1].line, blocks[1].body), (6, "material = \"y\"\n"));
    }

    #[test]
    fn brackets_inside_values_are_not_headers() {
        let text = "a = [\n[1, 2],\n]\ns = \"\"\"\n[[particles]]\n\"\"\"\nt = '''\n[x]'''\n[[particles]]\nposition = [\n 1,\n 2, 3]\n";
        let (head, blocks) = split(text).unwrap();
        assert_eq!(blocks.len(), 1);
        assert_eq!(blocks[0].line, 8);
        assert!(head.starts_with("a = [\n[1, 2],\n]\ns = \"\"\"\n[[particles]]\n"));
    }

    #[test]
    fn declines_what_it_does_not_take_apart() {
        // No block; a sub-table of particles; a quoted name; an unclosed array.
        assert!(split("name = \"a\"\n").is_none());
        assert!(split("[[particles]]\nmaterial = \"x\"\n[particles.extra]\nk = 1\n").is_none());
        assert!(split("[[\"particles\"]]\nmaterial = \"x\"\n").is_none());
        assert!(split("[[particles]]\nposition = [1,\n").is_none());
    }
}
