//! Text for messages a user reads: numbers in a readable width and quoted text clipped to a
//! bounded length, so that an error naming a bad cell or value stays one short line whatever
//! the input held.

/// Longest quoted text an error message shows, in characters (longer text is clipped with `...`).
pub const MAX_QUOTED: usize = 80;

/// A number for a message: plain decimal between 1e-4 and 1e9 in magnitude (shortest text that
/// round-trips), scientific notation outside (`1e308`, not 309 digits); `NaN`, `inf`, `-inf`
/// as such.
pub fn num(v: f64) -> String {
    if !v.is_finite() {
        return if v.is_nan() {
            "NaN".into()
        } else if v > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        };
    }
    let a = v.abs();
    if a == 0.0 || (1e-4..1e9).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// A number rounded to `digits` significant digits, shown as [`num`] shows it (`1.4e50`,
/// `12.35`).
pub fn sig(v: f64, digits: usize) -> String {
    if !v.is_finite() || v == 0.0 {
        return num(v);
    }
    let d = digits.clamp(1, 17) - 1;
    num(format!("{v:.d$e}").parse().unwrap_or(v))
}

/// `text` clipped to [`MAX_QUOTED`] characters (the first 77 and `...`).
pub fn clip(text: &str) -> String {
    clip_to(text, MAX_QUOTED)
}

/// `text` clipped to `max` characters (at least 4): the first `max - 3` characters and `...`.
pub fn clip_to(text: &str, max: usize) -> String {
    let max = max.max(4);
    if text.chars().count() <= max {
        return text.to_string();
    }
    let mut s: String = text.chars().take(max - 3).collect();
    s.push_str("...");
    s
}

/// Every double-quoted run of `message` longer than [`MAX_QUOTED`] characters clipped (for
/// messages built by other crates, such as serde's `invalid type: string "..."`).
pub fn clip_quoted(message: &str) -> String {
    let mut out = String::with_capacity(message.len().min(4096));
    let mut rest = message;
    while let Some(i) = rest.find('"') {
        out.push_str(&rest[..=i]);
        rest = &rest[i + 1..];
        match rest.find('"') {
            Some(j) => {
                out.push_str(&clip(&rest[..j]));
                out.push('"');
                rest = &rest[j + 1..];
            }
            None => {
                out.push_str(&clip(rest));
                rest = "";
            }
        }
    }
    out.push_str(rest);
    out
}

/// [`clip_quoted`], and every back-quoted (`` `...` ``) run clipped too: serde echoes an
/// unknown field or variant, or a string of the wrong type, whole in either form.
pub fn clip_marked(message: &str) -> String {
    let message = clip_quoted(message);
    let mut out = String::with_capacity(message.len());
    for (i, part) in message.split('`').enumerate() {
        if i > 0 {
            out.push('`');
        }
        // Odd parts lie between a pair of back quotes.
        if i % 2 == 1 {
            out.push_str(&clip(part));
        } else {
            out.push_str(part);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_stay_short() {
        assert_eq!(num(1e308), "1e308");
        assert_eq!(num(-2.5e-7), "-2.5e-7");
        assert_eq!(num(12.25), "12.25");
        assert_eq!(num(0.0), "0");
        assert_eq!(num(f64::NAN), "NaN");
        assert_eq!(num(f64::NEG_INFINITY), "-inf");
        assert!(num(123456789.0).len() < 12);
        assert_eq!(sig(1.4000173864544736e50, 4), "1.4e50");
        assert_eq!(sig(12.3456, 4), "12.35");
    }

    #[test]
    fn quoted_text_is_clipped() {
        let long = "x".repeat(20_000);
        let m = clip_quoted(&format!(
            "a.json: invalid type: string \"{long}\", expected f64"
        ));
        assert!(m.len() < 200, "{m}");
        assert!(m.ends_with("\", expected f64"), "{m}");
        assert_eq!(clip_quoted("no quotes"), "no quotes");
        assert_eq!(clip_quoted("\"short\""), "\"short\"");
        let unterminated = clip_quoted(&format!("x \"{long}"));
        assert!(unterminated.len() < 100);
        assert_eq!(clip_to("abcdef", 5), "ab...");
        let m = clip_marked(&format!("unknown field `{long}`, expected `a`"));
        assert!(m.len() < 150 && m.ends_with("expected `a`"), "{m}");
        assert_eq!(clip("é".repeat(100).as_str()).chars().count(), 80);
    }
}
