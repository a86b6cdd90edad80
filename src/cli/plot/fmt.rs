//! Numbers as a figure prints them: few digits, no exponent where a plain
//! number reads well.

/// `v` to four significant digits, trailing zeros dropped.
pub(crate) fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor() as i32;
    if !(-4..6).contains(&mag) {
        return format!("{v:.3e}");
    }
    let decimals = (3 - mag).max(0) as usize;
    trim(format!("{v:.decimals$}"))
}

/// A tick label: the value rounded to what the axis can tell (six
/// significant digits), so that 0.30000000000000004 reads 0.3.
pub(crate) fn tick(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return "0".to_string();
    }
    let mag = v.abs().log10().floor() as i32;
    if !(-4..7).contains(&mag) {
        return format!("{v:.2e}");
    }
    let decimals = (5 - mag).max(0) as usize;
    trim(format!("{v:.decimals$}"))
}

fn trim(s: String) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_plainly() {
        assert_eq!(num(7.912345), "7.912");
        assert_eq!(num(1000.0), "1000");
        assert_eq!(num(0.00314), "0.00314");
        assert_eq!(tick(0.30000000000000004), "0.3");
        assert_eq!(tick(-2.5), "-2.5");
        assert_eq!(tick(20000.0), "20000");
    }
}
