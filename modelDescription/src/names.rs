//! The grammar of `variableNamingConvention="structured"` (FMI 2.0 section 2.2.9).
//!
//! ```text
//! name       = identifier | "der(" identifier ["," unsignedInteger] ")"
//! identifier = B-name [arrayIndices] {"." B-name [arrayIndices]}
//! B-name     = nondigit {digit | nondigit} | Q-name
//! arrayIndices = "[" unsignedInteger {"," unsignedInteger} "]"
//! ```

/// Whether `name` is legal under the structured naming convention.
pub fn is_structured_name(name: &str) -> bool {
    let mut p = Parser {
        s: name.as_bytes(),
        i: 0,
    };
    let ok = if let Some(rest) = name.strip_prefix("der(") {
        p.i = name.len() - rest.len();
        p.identifier() && (!p.eat(b',') || p.unsigned()) && p.eat(b')')
    } else {
        p.identifier()
    };
    ok && p.i == p.s.len()
}

struct Parser<'a> {
    s: &'a [u8],
    i: usize,
}

impl Parser<'_> {
    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }

    fn eat(&mut self, c: u8) -> bool {
        let hit = self.peek() == Some(c);
        if hit {
            self.i += 1;
        }
        hit
    }

    fn identifier(&mut self) -> bool {
        loop {
            if !self.b_name() {
                return false;
            }
            if self.peek() == Some(b'[') && !self.array_indices() {
                return false;
            }
            if !self.eat(b'.') {
                return true;
            }
        }
    }

    fn b_name(&mut self) -> bool {
        match self.peek() {
            Some(c) if c == b'_' || c.is_ascii_alphabetic() => {
                while matches!(self.peek(), Some(c) if c == b'_' || c.is_ascii_alphanumeric()) {
                    self.i += 1;
                }
                true
            }
            Some(b'\'') => self.q_name(),
            _ => false,
        }
    }

    fn q_name(&mut self) -> bool {
        self.i += 1;
        let start = self.i;
        while let Some(c) = self.peek() {
            match c {
                b'\'' => {
                    self.i += 1;
                    return self.i - 1 > start;
                }
                b'\\' => {
                    self.i += 1;
                    if !matches!(
                        self.peek(),
                        Some(
                            b'\''
                                | b'"'
                                | b'?'
                                | b'\\'
                                | b'a'
                                | b'b'
                                | b'f'
                                | b'n'
                                | b'r'
                                | b't'
                                | b'v'
                        )
                    ) {
                        return false;
                    }
                    self.i += 1;
                }
                c if c.is_ascii_graphic() || c == b' ' => self.i += 1,
                _ => return false,
            }
        }
        false
    }

    fn array_indices(&mut self) -> bool {
        self.eat(b'[') && self.unsigned() && {
            while self.eat(b',') {
                if !self.unsigned() {
                    return false;
                }
            }
            self.eat(b']')
        }
    }

    fn unsigned(&mut self) -> bool {
        let start = self.i;
        while matches!(self.peek(), Some(c) if c.is_ascii_digit()) {
            self.i += 1;
        }
        self.i > start
    }
}

#[cfg(test)]
mod tests {
    use super::is_structured_name;

    #[test]
    fn legal_names() {
        for n in [
            "x",
            "agent[1].x[3]",
            "a.b.c",
            "der(x)",
            "der(agent[2].v[1],2)",
            "m[1,2]",
            "'quoted name'",
            "_u9",
        ] {
            assert!(is_structured_name(n), "{n} should be legal");
        }
    }

    #[test]
    fn illegal_names() {
        for n in [
            "", "1x", "a..b", "a[", "a[]", "a[1", "a.", "der(x", "x y", "a[-1]", "''", "a[1]b",
        ] {
            assert!(!is_structured_name(n), "{n:?} should be illegal");
        }
    }
}
