//! Names in messages and lists: a path as every message shows it, on one line whatever it
//! holds ([`path`]), and the first name a list gives twice ([`first_repeated`]), the one check
//! behind every refusal of a repeated marker or bone.

use std::fmt::{self, Write};
use std::path::Path;

/// `p` for a message: as `Path::display` shows it, with the characters that would break the
/// message's line (control characters such as a newline or a tab, and the Unicode line and
/// paragraph separators) escaped as Rust's `{:?}` escapes them (`\n`, `\t`, `\u{1b}`); every
/// other character, backslashes and quotes too, is shown as it is.
pub fn path(p: &Path) -> PathText<'_> {
    PathText(p)
}

/// A path shown on one line ([`path`]).
#[derive(Debug, Clone, Copy)]
pub struct PathText<'a>(&'a Path);

impl fmt::Display for PathText<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        one_line(&self.0.display().to_string(), f)
    }
}

/// `text` with the characters that end or bend a line escaped (see [`path`]).
fn one_line(text: &str, f: &mut fmt::Formatter<'_>) -> fmt::Result {
    for c in text.chars() {
        if c.is_control() || matches!(c, '\u{2028}' | '\u{2029}') {
            write!(f, "{}", c.escape_debug())?;
        } else {
            f.write_char(c)?;
        }
    }
    Ok(())
}

/// The first item of `items` that an earlier one equals, if any.
pub fn first_repeated<T: PartialEq>(items: &[T]) -> Option<&T> {
    items.iter().enumerate().find(|&(i, x)| items[..i].contains(x)).map(|(_, x)| x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_path_is_shown_on_one_line_and_only_breaking_characters_are_escaped() {
        let p = Path::new("dir/a\nb\tc\r\u{1b}\u{2028}d \\ \"é\".trc");
        assert_eq!(path(p).to_string(), "dir/a\\nb\\tc\\r\\u{1b}\\u{2028}d \\ \"é\".trc");
        assert_eq!(path(Path::new("plain/x.trc")).to_string(), "plain/x.trc");
    }

    #[test]
    fn the_first_repeat_is_found() {
        assert_eq!(first_repeated(&["a", "b", "c", "b", "a"]), Some(&"b"));
        assert_eq!(first_repeated(&["a", "b"]), None);
        assert_eq!(first_repeated::<&str>(&[]), None);
    }
}
